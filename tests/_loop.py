"""The smallest whole autonomy loop that still runs every stage (shared by the end-to-end tests).

One valve at two current levels, two demonstrated pick cells and one empty one whose object
and grasp the memory knows from the two (the robot infers the object and decides the grasp;
a cell of an object never shown would be taken for a shown one and answered exactly).
"""

TINY = {
    "valve_per_level": 2,
    "pick_per_cell": 2,
    "seeds": 1,
    "turns": 1,
    "pick_attempts": 1,
    "valves": (1,),
    "held_out": 1,
    "levels": ("none", "high"),
    "cells": (("pick-up", "box", "top"), ("pick-up", "stone", "lateral")),
    "empty": (("pick-up", "box", "lateral"),),
}
