# One corner flag post seen by the omni-camera (chapter 5.3, eq. 38).

# Corner flags, field frame: +x towards the BLUE goal, +y to the left of +x.
uint8 FRONT_LEFT = 0   # (+x, +y)
uint8 FRONT_RIGHT = 1  # (+x, -y)
uint8 BACK_LEFT = 2    # (-x, +y)
uint8 BACK_RIGHT = 3   # (-x, -y)
uint8 UNKNOWN = 255    # colour seen, corner not identified

# Ends of the field, from the flag's colour bands (FieldGeometry.flags()).
uint8 END_UNKNOWN = 0
uint8 END_BLUE = 1     # blue-yellow-blue, at +x (FRONT_*)
uint8 END_YELLOW = 2   # yellow-blue-yellow, at -x (BACK_*)

# Which corner [enum]; UNKNOWN when left/right could not be told (end may still be known).
uint8 flag
# Which end of the field the bands say [enum END_*].
uint8 end
# Bearing of the flag's base, base_link, counter-clockwise from +x, in [-pi, pi) [rad].
float64 bearing
# Ground distance to the flag's base from the flag distance map [m]; 0 when has_distance is false.
float64 distance
# True when distance holds an estimate.
bool has_distance
# Apparent size of the flag in the image [px].
float32 size
# Detection confidence in [0, 1] [-].
float32 confidence
