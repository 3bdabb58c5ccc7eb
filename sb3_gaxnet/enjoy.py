"""``python -m sb3_gaxnet.enjoy``: rl_zoo3's ``enjoy`` with this package's algorithms
(e.g. ``--algo gaxnet_qmix --env UAVURLLC-v0 -f logs --no-render -n 200``).

Two differences from the Zoo's: the log folder defaults to ``logs`` (where ``make train`` and
``python -m sb3_gaxnet.train`` write), and nothing is ever downloaded: where the Zoo would fetch a
pretrained agent from the Hugging Face Hub, this command stops with an error instead. It loads
the model with ``load``, which unpickles the file: load only files you trust.
"""

from __future__ import annotations

import sys

from sb3_gaxnet.zoo import register_algorithms

DEFAULT_FOLDER = "logs"


def _no_download(algo: str, env_name: str, folder: str, **_) -> None:
    raise SystemExit(
        f"no trained {algo} model for {env_name} in {folder!r}, and sb3-gaxnet downloads nothing at run time: "
        f"train one first (make train, or python -m sb3_gaxnet.train --algo {algo} --env {env_name} -f {DEFAULT_FOLDER}) "
        "and pass its log folder with -f"
    )


def enjoy_argv(argv: list[str]) -> list[str]:
    """``argv`` with ``-f logs`` added when no log folder is given."""
    if any(arg in ("-f", "--folder") or arg.startswith("--folder=") for arg in argv[1:]):
        return list(argv)
    return [*argv, "-f", DEFAULT_FOLDER]


def main() -> None:
    register_algorithms()
    import rl_zoo3.enjoy

    rl_zoo3.enjoy.download_from_hub = _no_download
    sys.argv = enjoy_argv(sys.argv)
    rl_zoo3.enjoy.enjoy()


if __name__ == "__main__":
    main()
