"""RLC on a Franka arm through libfranka (the ``franka`` extra): ``rlc robot run``.

:mod:`.schema` (the keys of a robot config), :mod:`.config` (its checks against the arm), :mod:`.limits` (the FR3's
limits), :mod:`.protocol` (the URDF the robot serves), :mod:`.connection` (pylibfranka reduced to read/write),
:mod:`.approach` (the move to the task's start), :mod:`.session` (the 1 kHz loop and its stops), :mod:`.checkpoint`
(memory checkpoints off the loop), :mod:`.results` (metrics, figures, report).
"""
