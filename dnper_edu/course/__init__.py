r"""Learning aids for the chapters: quick mode, measurements the chapters share, exercise checks.

* `dnper_edu.course.chapters`: quick mode (`budget`) and Chapter 2's Monte-Carlo Q values;
* `dnper_edu.course.exercises`: the ``check_*`` functions that test a learner's code against the
  library's.

The algorithm itself lives one level up, in `dnper_edu`; nothing here is needed to train.
"""

from .chapters import QUICK, budget, pendulum_true_q

__all__ = ["QUICK", "budget", "pendulum_true_q"]
