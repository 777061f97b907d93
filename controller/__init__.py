"""The DC-F² controller, in four layers whose imports run one way (``tests/test_layers.py``):

``cli`` (command lines) → ``experiments`` (scenario runs, suites, sweeps, metrics) → ``control`` (the 40 ms loop,
``drive``) → ``planner`` (DC-F² and its maths), and ``experiments`` → ``viz`` (figures, recordings, replay).
"""
