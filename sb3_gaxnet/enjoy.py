"""``python -m sb3_gaxnet.enjoy``: rl_zoo3's ``enjoy`` with this package's algorithms
(e.g. ``--algo gaxnet_qmix --env UAVURLLC-v0 -f logs --no-render -n 200``).

Three differences from the Zoo's: the log folder defaults to ``logs`` (where ``make train`` and
``python -m sb3_gaxnet.train`` write); nothing is ever downloaded (where the Zoo would fetch a
pretrained agent from the Hugging Face Hub, this command stops with an error instead); and the run
folder's ``config.yml`` and ``args.yml``, which the Zoo reads with ``yaml.UnsafeLoader``, are read as
data (:class:`RunFolderLoader`, :func:`~sb3_gaxnet.zoo.parse_entry`), with ``--env-kwargs`` values
parsed as literals. It still loads the model with ``load``, which unpickles the file (and a
``vecnormalize.pkl`` beside it): load only files you trust.
"""

from __future__ import annotations

import sys
import types
from typing import IO, Any

import yaml

from sb3_gaxnet.zoo import LiteralStoreDict, ZooConfigError, parse_entry, register_algorithms

DEFAULT_FOLDER = "logs"


class RunFolderLoader(yaml.SafeLoader):
    """YAML's safe loader, plus the two Python tags the Zoo writes in a run folder, as data: ``OrderedDict``
    (``config.yml``, ``args.yml``) and tuples. Any other tag, such as ``!!python/object/apply:os.system``, is refused."""


def _ordered_dict(loader: RunFolderLoader, node: yaml.Node) -> dict[Any, Any]:
    (pairs,) = loader.construct_sequence(node, deep=True)  # yaml.dump writes OrderedDict(pairs) as its one argument
    return dict(pairs)


RunFolderLoader.add_constructor("tag:yaml.org,2002:python/object/apply:collections.OrderedDict", _ordered_dict)
RunFolderLoader.add_constructor(
    "tag:yaml.org,2002:python/tuple", lambda loader, node: tuple(loader.construct_sequence(node, deep=True))
)


def load_run_yaml(stream: IO[str], Loader: type = RunFolderLoader) -> Any:
    """A run folder's YAML file as data: :class:`RunFolderLoader` whatever ``Loader`` says, and a mapping's Zoo values
    parsed (:func:`~sb3_gaxnet.zoo.parse_entry`), so that the Zoo evaluates none of them.

    :raises ZooConfigError: the file holds anything else
    """
    source = getattr(stream, "name", "a run folder's YAML")
    try:
        data = yaml.load(stream, Loader=RunFolderLoader)
    except yaml.constructor.ConstructorError as error:
        raise ZooConfigError(f"{source} is not data as the Zoo writes it ({error.problem}), and it is not run") from None
    return parse_entry(data, source) if isinstance(data, dict) else data


#: What rl_zoo3's ``enjoy`` and ``utils`` modules see as ``yaml``: their ``yaml.load(f, Loader=yaml.UnsafeLoader)``
#: of a run folder's ``config.yml`` and ``args.yml`` becomes :func:`load_run_yaml`.
RUN_FOLDER_YAML = types.SimpleNamespace(load=load_run_yaml, UnsafeLoader=RunFolderLoader)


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


def main(argv: list[str] | None = None) -> None:
    """Run the Zoo's ``enjoy`` on ``argv`` (default: the command line)."""
    register_algorithms()
    import rl_zoo3.enjoy
    import rl_zoo3.utils

    rl_zoo3.enjoy.download_from_hub = _no_download
    rl_zoo3.enjoy.StoreDict = LiteralStoreDict
    rl_zoo3.enjoy.yaml = rl_zoo3.utils.yaml = RUN_FOLDER_YAML
    sys.argv = enjoy_argv([sys.argv[0], *(sys.argv[1:] if argv is None else argv)])
    try:
        rl_zoo3.enjoy.enjoy()
    except ZooConfigError as error:
        raise SystemExit(f"python -m sb3_gaxnet.enjoy: {error}") from None


if __name__ == "__main__":
    main()
