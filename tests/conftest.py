import os
import warnings

import pytest
import torch

os.environ.setdefault("MPLBACKEND", "Agg")
torch.set_num_threads(1)

# SB3's env checker warns that the multi-agent Dict observation holds 2-D and 3-D arrays (it expects
# images or vectors); the package's own policies read them, so these warnings are expected here.
SB3_SHAPE_WARNINGS = [
    "Your observation .* has an unconventional shape",
    "It seems that your observation .* is an image",
    "It seems that your observation space .* is an image",
    "Treating image space as channels-last",
    "The minimal resolution for an image",
]


@pytest.fixture
def quiet_sb3_shape_warnings():
    with warnings.catch_warnings():
        for message in SB3_SHAPE_WARNINGS:
            warnings.filterwarnings("ignore", message=message)
        yield
