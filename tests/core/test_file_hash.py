"""file_sha256: the whole file across read chunks, as hashlib gives it; both paths' model ids are built on it."""

import hashlib

from sdt_core.data import DEFAULT_MODEL, DEMO_SPEECH
from sdt_core.file_hash import CHUNK, file_sha256
from sdt_core.formats.checkpoint import model_id
from sdt_core.numpy_engine import model_id as numpy_model_id


def test_a_file_of_several_chunks_hashes_whole():
    assert DEFAULT_MODEL.stat().st_size > 2 * CHUNK
    assert file_sha256(DEFAULT_MODEL) == hashlib.sha256(DEFAULT_MODEL.read_bytes()).hexdigest()
    assert file_sha256(DEMO_SPEECH) == hashlib.sha256(DEMO_SPEECH.read_bytes()).hexdigest()


def test_both_paths_name_the_model_alike():
    name = model_id(DEFAULT_MODEL)
    assert name == numpy_model_id(DEFAULT_MODEL) and name.endswith(f"-{file_sha256(DEFAULT_MODEL)[:12]}")
