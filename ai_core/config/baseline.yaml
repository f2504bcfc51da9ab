# Role table "baseline": a simple opponent to measure the others against. One keeper; the robot
# nearest to the ball chases it (method greedy: entries in order, each to its cheapest free robot,
# so the Attacker goes to the nearest field player); the other two hold fixed spots in the own half
# as CenterFieldSupporters (a line next to Attacker, so the chaser may change every decision the
# queue allows). The same rows in every GameState. Format and checks: ai_core/roles.py.
name: baseline
method: greedy
defaults:
  GoalKeeper: {home: [0.03, 0.0]}
  Attacker: {home: [0.5, 0.0], ball_weight: 1.0, shooting_distance: 2.5}
  CenterFieldSupporter: {home: [0.35, 0.0]}
  Kicker: {home: [0.5, 0.0], ball_weight: 1.0, shooting_distance: 2.5}
  Wall: {home: [0.15, 0.0], ball_weight: 0.6}
  Park: {home: [0.3, 0.0]}
states:
  HighDefence: &open
    - GoalKeeper
    - Attacker
    - {role: CenterFieldSupporter, home: [0.35, 0.5]}
    - {role: CenterFieldSupporter, home: [0.35, -0.5]}
  MedDefence: *open
  LowDefence: *open
  LowAttack: *open
  MedAttack: *open
  HighAttack: *open
  SetPieceOwn:
    - GoalKeeper
    - Kicker
    - {role: CenterFieldSupporter, home: [0.35, 0.5]}
    - {role: CenterFieldSupporter, home: [0.35, -0.5]}
  SetPieceOpponent:
    - GoalKeeper
    - Wall
    - {role: CenterFieldSupporter, home: [0.35, 0.5]}
    - {role: CenterFieldSupporter, home: [0.35, -0.5]}
  Stopped:
    - GoalKeeper
    - {role: Park, home: [0.3, 0.6]}
    - {role: Park, home: [0.3, -0.6]}
    - {role: Park, home: [0.28, 0.0]}
