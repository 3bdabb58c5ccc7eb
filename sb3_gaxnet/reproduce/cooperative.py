"""``python -m sb3_gaxnet.reproduce.cooperative``: the value learners on a standard cooperative benchmark.

QMIX, VDN and GAXNet (and the uniformly random policy) x seeds on any registered task
(:mod:`sb3_gaxnet.tasks`; ``--env``), by default MPE's cooperative navigation (``MPESimpleSpread-v4``,
the ``mpe`` extra). It is :mod:`sb3_gaxnet.reproduce.cli` with other defaults: the same runner, options,
run folders (``<out>/<env id>/<hparams>/<learner>/seed_<k>/``) and tables. The budget counts joint env
steps (``--steps``; MPE's 200 000 steps are 8 000 episodes of 25 steps). VDN is QMIX's Zoo entry with
``mixer: vdn``, so the two differ in the mixer alone.

The **return** of an episode is the sum over its steps of the joint env's reward; for the MPE
tasks of :mod:`sb3_gaxnet.mpe` that is the sum over agents of their rewards (MPE's usual return).
Each run greedily evaluates ``--eval-episodes`` episodes (32; seeds 10 000 and up, the same for every
learner and evaluation) every ``--eval-every`` steps (10 000) and ``--final-episodes`` episodes (100;
seeds 20 000 and up) at the end. The tables (IQM over seeds with 95 % bootstrap intervals),
``seeds.csv`` and the learning curves go to ``<out>/<env id>/<hparams>/``.
"""

from __future__ import annotations

import sys

from sb3_gaxnet.mpe import SIMPLE_SPREAD_ID
from sb3_gaxnet.reproduce import cli

DEFAULT_ENV = SIMPLE_SPREAD_ID
DEFAULT_OUT = "benchmark_runs_cooperative"
COOPERATIVE = cli.Command(
    "python -m sb3_gaxnet.reproduce.cooperative",
    __doc__.split("\n\n")[0],
    ("qmix", "vdn", "gaxnet", "random"),
    (DEFAULT_ENV,),
    DEFAULT_OUT,
)


def main(argv: list[str] | None = None) -> None:
    cli.main(argv, COOPERATIVE)


if __name__ == "__main__":
    main(sys.argv[1:])
