"""Layout of an agent's state vector, shared by the plant, controllers and detector.

``state`` is ``(..., 12)``: position [m; world], velocity [m/s; world], Euler angles
[rad; ZYX, stored roll, pitch, yaw], body rates [rad/s; body].
"""

POS = slice(0, 3)
VEL = slice(3, 6)
EULER = slice(6, 9)
OMEGA = slice(9, 12)
STATE_SIZE = 12
