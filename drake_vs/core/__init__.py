"""The maths, in plain functions of arrays, and the servo core that steps them once per tick."""
