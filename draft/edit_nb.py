import nbformat
from pathlib import Path

def edit(path, i, old, new):
    nb = nbformat.read(path, as_version=4)
    src = nb.cells[i].source
    assert old in src, (path, i, old[:60])
    nb.cells[i].source = src.replace(old, new)
    nbformat.write(nb, path)

import sys
if sys.argv[1:] != ["ch8-only"]:
  pass
ch6 = "notebooks/06_beyond_pendulum.ipynb"
edit(ch6, 7, """$\\sigma = 0.5$ on several seeds. Its committed results are read here: the older grid
(`results/reproduction/cells`, 3 seeds) and, if present, the rerun at the current code
(`results/reproduction/rerun/cells`, run on the exact sampler at one commit; its MountainCar cells are complete, 5 seeds each: the cell
prints how many seeds each holds).""", """$\\sigma = 0.5$ on 5 seeds. Its committed results are read here: the reproduction
(`results/reproduction/cells`, 5 seeds, run at one commit on the exact rank sampler) and the previous
grid (`results/reproduction/previous/cells`, 3 seeds, on the library's earlier, approximate rank
sampler, which replayed new transitions too often).""")
edit(ch6, 8, """    grids["old (cells)"] = collect(results / "cells")
    if (results / "rerun" / "cells" / "MountainCarContinuous-v0").is_dir():
        grids["rerun"] = collect(results / "rerun" / "cells")""", """    if (results / "previous" / "cells").is_dir():
        grids["previous grid"] = collect(results / "previous" / "cells")
    grids["reproduction"] = collect(results / "cells")""")
edit(ch6, 9, """Every DDPG and TD3 run solves MountainCar, in both grids (3 of 3 before, 5 of 5 in the rerun), and so
does DNPER-DDPG with uniform replay (5 of 5 in the rerun).""", """Every DDPG and TD3 run solves MountainCar, in both grids (3 of 3 before, 5 of 5 in the reproduction), and so
does DNPER-DDPG with uniform replay (5 of 5 in the reproduction).""")
edit(ch6, 9, """In the rerun, two failures in ten prioritised runs""", """In the reproduction, two failures in ten prioritised runs""")
edit(ch6, 13, """longer: in the previous grid DNPER-DDPG's three seeds end at 277, 230 and 214, TD3's at 260, 93 and 266,
PPO's at 181, 219 and 238, while DDPG and PER-DDPG end below 0. (The rerun's LunarLander cells land one
by one; the cell above prints those finished when this copy was made, and how many seeds each has.)""", """longer: there DNPER-DDPG's five seeds end at 245, 268, 137, 226 and 89, TD3's at 201, 266, 87, 220 and
268, PPO's at 216, 209, 217, 188 and 212, while DDPG and PER-DDPG end below 40 (the cell above prints
them, and the previous grid's three seeds beside them).""")
edit(ch6, 18, """only failures are prioritised runs (1 of 5 PER-DDPG and 1 of 5 DNPER-DDPG in the rerun).""", """only failures are prioritised runs (1 of 5 PER-DDPG and 1 of 5 DNPER-DDPG).""")
edit("notebooks/01_ddpg.ipynb", 23, """20 000-step DDPG runs (`results/reproduction/rerun`)""", """20 000-step DDPG runs (`results/reproduction`)""")
ch8 = "notebooks/08_reproduction.ipynb"
edit(ch8, 0, """The previous reproduction grid ran DDPG, PER-DDPG, TD3, PPO (from
Stable-Baselines3) and DNPER-DDPG on Pendulum-v1 (5 seeds), MountainCarContinuous-v0 and
LunarLanderContinuous-v3 (3 seeds each), plus three ablations of DNPER-DDPG on Pendulum and one (uniform replay) on LunarLander, and
committed its small result files under `results/reproduction/`. This chapter reads them.

*Which results.* The committed report is the reproduction made with the library's earlier,
approximate rank sampler (it replayed new transitions about 3.5 times too often) and seeds whose
random streams overlapped. A rerun on the exact sampler with independent seeds, 5 seeds everywhere,
is under way: its finished cells are in `results/reproduction/rerun/` (Pendulum and MountainCar
complete, LunarLander running; `experiments/reproduce.sh` is that rerun). The Reproduction page of
the site already reports the rerun's Pendulum and MountainCar results; this chapter moves to the
rerun when LunarLander is complete. Chapter 6 already reads the rerun's MountainCar cells. If they
are not there (a fresh checkout without them, or the docs build), it runs a small comparison itself
and says so.""", """The reproduction grid (`experiments/reproduce.sh`) ran DDPG, PER-DDPG, TD3, PPO (from
Stable-Baselines3) and DNPER-DDPG on Pendulum-v1, MountainCarContinuous-v0 and LunarLanderContinuous-v3,
5 seeds each, plus ablations of DNPER-DDPG (three on Pendulum, uniform replay on MountainCar, uniform
replay and no reward term on LunarLander), every cell at one commit on the exact rank sampler. Its
small result files are committed under `results/reproduction/`. This chapter reads them. If they are
not there (a fresh checkout without them), it runs a small comparison itself and says so.

(An earlier grid, on the library's first, approximate rank sampler, which replayed new transitions
about 3.5 times too often, with 3 seeds on MountainCar and LunarLander, is kept in
`results/reproduction/previous/`; the site's Reproduction page says what changed.)""")
print("ok")
edit(ch8, 9, """  order of magnitude off from what DDPG and TD3 do with today's tooling: here DDPG, PER-DDPG, TD3,
  DNPER-DDPG and its ablations reach -200 within a few thousand *steps* (tens of episodes) and end
  between -146 and -151. PPO is the exception: on-policy, with the same 20 000 steps, it ends at
  -1160 and never reaches -200 (it needs hundreds of thousands of steps on Pendulum).""", """  order of magnitude off from what DDPG and TD3 do with today's tooling: here DDPG, PER-DDPG, TD3,
  DNPER-DDPG and its ablations reach -200 within a few thousand *steps* (tens of episodes) on four
  seeds of five (seed 3 is harder for all of them), and their means end between -153 and -156 (-179
  for `dnper-actor-q1`, two of whose seeds end below -200). PPO is the exception: on-policy, with the
  same 20 000 steps, it ends at -1208 and never reaches -200 (it needs hundreds of thousands of steps
  on Pendulum).""")
