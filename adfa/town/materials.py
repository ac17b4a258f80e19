"""Material ids shared by the scene builders and the shaders, and what each one's parameters a, b mean."""

from __future__ import annotations

ROAD = 0      # a = (asphalt tint, zebra at start 0/1, zebra at end 0/1, seed); b = (lane w, park -, park +, length)
PAVEMENT = 1  # a = (tint, 0, 0, seed); slabs on top faces, kerb stone on the sides
FACADE = 2    # a = (wall rgb, seed); b = (floor height, window spacing, shop ground floor 0/1, style 0-3)
FOLIAGE = 3   # a = (leaf rgb, seed)
PLAIN = 4     # a = (albedo rgb, roughness noise amplitude)
SIGN = 5      # a = (plate centre xyz, seed); b = (kind 0-3, front normal x, y, half size)
EMITTER = 6   # a = (albedo rgb by day, 0); b = (radiance rgb when lit, lit at night 0/1)
CAR = 7       # a = (paint rgb, seed); b = (0 body / 1 cabin, 0, 0, 0)
GROUND = 8    # a = (tint, 0, 0, seed): rough land outside the streets

NAMES = {ROAD: "ROAD", PAVEMENT: "PAVEMENT", FACADE: "FACADE", FOLIAGE: "FOLIAGE", PLAIN: "PLAIN", SIGN: "SIGN",
         EMITTER: "EMITTER", CAR: "CAR", GROUND: "GROUND"}
