# Role table "full" of the AI Core (chapter 7.2.1): four roles for every GameState, in priority
# order (with fewer active robots the last entries stay unfilled), GoalKeeper first.
# home: [fx, fy] as a fraction of the field seen from the own goal: fx 0 = own goal line,
#   1 = opponent goal line; fy in [-1, 1] of the half width, + to the left facing the attack.
# ball_weight: the assignment's target point is home + ball_weight * (ball - home).
# shooting_distance [m], max_speed [m/s, 0 = robot default], pass_to: a role of the same state.
# Priority: the ball-chasing Attacker comes right after the keeper (HighDefence: after the
# CenterDefence), so with two or three robots the goal and the ball are covered first.
# Format and checks: ai_core/roles.py.
name: full
method: optimal
defaults:
  GoalKeeper: {home: [0.03, 0.0]}
  CenterDefence: {home: [0.2, 0.0], ball_weight: 0.2}
  Defender: {home: [0.25, 0.45], ball_weight: 0.3}
  CenterFieldSupporter: {home: [0.45, 0.0], ball_weight: 0.3}
  Supporter: {home: [0.6, -0.4], ball_weight: 0.4}
  Attacker: {home: [0.6, 0.0], ball_weight: 1.0, shooting_distance: 4.0}
  Kicker: {home: [0.5, 0.0], ball_weight: 1.0, shooting_distance: 3.0}
  Receiver: {home: [0.65, 0.4], ball_weight: 0.3}
  Wall: {home: [0.15, 0.0], ball_weight: 0.6}
  Park: {home: [0.3, 0.8]}
states:
  HighDefence:      # the opponents have the ball in our quarter: press it, close the goal
    - GoalKeeper
    - {role: CenterDefence, home: [0.12, 0.0], ball_weight: 0.4}
    - {role: Attacker, shooting_distance: 4.0}
    - {role: Defender, home: [0.15, 0.5], ball_weight: 0.4}
  MedDefence:       # our ball in our quarter: build up
    - GoalKeeper
    - Attacker
    - {role: CenterDefence, home: [0.15, 0.0]}
    - {role: Defender, home: [0.25, -0.5]}
  LowDefence:       # ball in our second quarter, either team
    - GoalKeeper
    - Attacker
    - {role: CenterDefence, home: [0.2, 0.0]}
    - {role: CenterFieldSupporter, home: [0.45, 0.3]}
  LowAttack:        # the opponents have the ball in their second quarter
    - GoalKeeper
    - Attacker
    - {role: CenterDefence, home: [0.25, 0.0]}
    - {role: CenterFieldSupporter, home: [0.5, -0.3]}
  MedAttack:        # the chapter's example: GoalKeeper, CenterDefence, Supporter, Attacker
    - GoalKeeper
    - {role: Attacker, shooting_distance: 4.0}
    - {role: CenterDefence, home: [0.3, 0.0]}
    - {role: Supporter, home: [0.65, -0.4], ball_weight: 0.4}
  HighAttack:       # our ball in their quarter
    - GoalKeeper
    - {role: Attacker, shooting_distance: 4.5}
    - {role: CenterDefence, home: [0.4, 0.0]}
    - {role: Supporter, home: [0.75, 0.4], ball_weight: 0.5}
  SetPieceOwn:      # kick-off, throw-in, corner, goal kick, free kick, penalty, dropped ball
    - GoalKeeper
    - {role: Kicker, pass_to: Receiver}
    - Receiver
    - CenterDefence
  SetPieceOpponent: # their set piece: keep the distance between ball and goal
    - GoalKeeper
    - Wall
    - CenterDefence
    - Defender
  Stopped:          # STOP, HALT, before the match, half time
    - GoalKeeper
    - {role: Park, home: [0.3, 0.6]}
    - {role: Park, home: [0.3, -0.6]}
    - {role: Park, home: [0.28, 0.0]}
