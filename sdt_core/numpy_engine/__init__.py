"""The shipped model family in numpy: generation inside Blender's own Python, with no torch.

``load_model(path)`` reads our model file without the safetensors or torch packages (``model_file.py``);
``generate_take(model, audio)`` gives the same :class:`~sdt_core.formats.take_file.Take` as the torch path
(``sdt_core.inference.generate_file``), to 1e-4 of it: the mel front-end (``mel.py``), the generator with its
convolutions as matrix products (``generator.py``, ``ops.py``, ``products.py``), the torch path's own windows and
blending (``sdt_core.inference.window_plan``), template choice and pixel conversion. Audio comes through Blender's
``aud`` module, soundfile, or a numpy WAV reader (``speech.py``). Imports nothing beyond numpy and the standard
library (tests/core/numpy_engine/test_imports.py checks it with torch blocked).
"""

from .model import NumpyModel, load_model
from .model_file import model_id, open_model_file
from .speech import available_backends, read_speech
from .take import generate_normalised, generate_take

__all__ = ["NumpyModel", "available_backends", "generate_normalised", "generate_take", "load_model", "model_id",
           "open_model_file", "read_speech"]
