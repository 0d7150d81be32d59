"""The paper's evaluation protocol, run in many worlds at once (``tasks/evaluate.py`` is the CLI).

- ``protocol``: test ranges, command grids and touchdown schedules, the paper's numbers
- ``runner``: roll a policy out and collect one record per clock touchdown
- ``experiments``: constant-command sweep, random commands, constant step length, the varying
  sequence, one- and two-step maneuvers
- ``robustness``: pushes and uneven ground
- ``plots``, ``report``: figures and ``report.md``
"""
