"""``python -m sb3_gaxnet.enjoy``: rl_zoo3's ``enjoy`` with this package's algorithms
(e.g. ``--algo gaxnet_qmix --env UAVURLLC-v0 -f logs --no-render -n 200``)."""

from __future__ import annotations

from sb3_gaxnet.zoo import register_algorithms


def main() -> None:
    register_algorithms()
    from rl_zoo3.enjoy import enjoy

    enjoy()


if __name__ == "__main__":
    main()
