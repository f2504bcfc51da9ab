# A role of chapter 7.2 (assigned by the AI Core, run by the Role Engine).

uint8 NONE = 0
uint8 GOAL_KEEPER = 1
uint8 CENTER_DEFENCE = 2
uint8 DEFENDER = 3
uint8 SUPPORTER = 4
uint8 CENTER_FIELD_SUPPORTER = 5
uint8 ATTACKER = 6
# Set-piece roles.
uint8 KICKER = 7        # takes kick-off, throw-in, corner, goal kick, free kick
uint8 RECEIVER = 8      # receives the set-piece pass
uint8 WALL = 9          # keeps the distance rule between ball and own goal
uint8 PARK = 10         # stand still at a parking spot

# The role [enum].
uint8 id
