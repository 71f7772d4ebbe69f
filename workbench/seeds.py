"""The range of every seed a user gives (a simulation's, a sampled study space's).

numpy's and PyBullet's seeds are 32-bit: a larger one would be cut without a word, so every
entry point refuses it by name instead.
"""

MAX_SEED = 2**32 - 1
