"""Evaluation of the paper's controller and trained runs on held-out episodes (what
``evaluate.py`` runs).

- :mod:`~agents.evaluation.policies`: the baseline and run folders as policies, per task.
- :mod:`~agents.evaluation.episodes`: one episode flown and its metrics
  (:mod:`aerobat_gym.metrics`).
- :mod:`~agents.evaluation.intervals`: IQM and mean with stratified-bootstrap intervals
  (rliable), and the issue's target.
- :mod:`~agents.evaluation.report`, :mod:`~agents.evaluation.plots`: tables (from a finished
  evaluation's ``report.json``: :func:`~agents.evaluation.report.markdown_table`), CSV/JSON,
  figures.
- :mod:`~agents.evaluation.shipped`: the layout of ``agents/trained/`` and its
  ``shipped.json`` (:func:`~agents.evaluation.shipped.write_shipped` writes it).
- :mod:`~agents.evaluation.run`: from loaded policies to the output folder.
- :mod:`~agents.evaluation.robustness`: held-out physics conditions (``evaluate.py
  --physics``) and the table comparing PPO with the baseline on each.
- :mod:`~agents.evaluation.video`: an episode as a real-time MP4 or GIF.

Output folder (new for every evaluation)::

    episodes.csv, episodes.json   one row per (task, policy, run, seed): every metric,
                                  the reward terms, the termination reason
    report.json                   settings, held-out seeds, definitions, per task and
                                  policy row every metric's mean and IQM with 95 %
                                  intervals, the target's verdict (PASS / FAIL / n/a)
    report.md                     per task: the IQM table and the verdict, then the means
                                  (:func:`~agents.evaluation.report.markdown_table`)
    intervals_<Task>.png          rliable's interval-estimate plot
    pitch_<Task>.png              pitch traces of the first episodes
    video_<Task>_<policy>.mp4     with --video: the first seed's episode in real time
                                  (:mod:`~agents.evaluation.video`; .gif without an MP4
                                  encoder)

With ``--physics``: that folder per condition (``nominal/``, ``mass/``, ...), and at the top
``robustness.json`` and ``robustness.md`` (:mod:`~agents.evaluation.robustness`).
"""
