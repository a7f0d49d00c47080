r"""Study tooling around the algorithm: experiments, statistics and the paper's tables.

* `dnper_edu.study.grid`: ``dnper-edu compare``, a resumable grid of algorithms x environments x seeds;
* `dnper_edu.study.metrics`: what a run measured (final return, first step at the threshold,
  convergence), bootstrap confidence intervals and the verdict rule;
* `dnper_edu.study.report`: tables like the paper's IV-IX and a Figure 6 per environment;
* `dnper_edu.study.paper`: the paper's own numbers and its arithmetic errata;
* `dnper_edu.study.plots`: the matplotlib figures of runs and comparisons;
* `dnper_edu.study.sb3`: PPO, the paper's fifth algorithm, from Stable-Baselines3.

None of it is needed to train DNPER-DDPG; the algorithm lives one level up, in `dnper_edu`.
"""
