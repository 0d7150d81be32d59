"""The paper's evaluation protocol, run in many worlds at once (``tasks/evaluate.py`` is the CLI).

- ``protocol``: test ranges, command grids and touchdown schedules, the paper's numbers
- ``runner``: roll a policy out and collect one record per clock touchdown
- ``experiments``: constant-command sweep, random commands, and the shared walking helpers
- ``hardware``: constant step length, the varying sequence, one- and two-step maneuvers
- ``robustness``: pushes and uneven ground
- ``context``: settings, policy and output folder shared by a run; provenance of every result
- ``plots``, ``report``: figures and ``report.md``
"""
