"""Error classes: one line naming the file, the same error after crossing a process boundary."""

from __future__ import annotations

import pickle

import pytest

from fusion_core import errors
from fusion_core.errors import FileError, InputFileError, OutputFileError

FILE_ERRORS = [
    cls for cls in vars(errors).values() if isinstance(cls, type) and issubclass(cls, FileError)
]


@pytest.mark.parametrize("cls", FILE_ERRORS, ids=lambda cls: cls.__name__)
def test_file_errors_name_path_and_line_and_survive_pickling(cls, tmp_path):
    error = cls(tmp_path / "000001.txt", "field 3: expected an integer", line=7)
    assert str(error) == f"{tmp_path / '000001.txt'}:7: field 3: expected an integer"
    restored = pickle.loads(pickle.dumps(error))
    assert type(restored) is cls and str(restored) == str(error)
    assert (restored.path, restored.problem, restored.line) == (error.path, error.problem, 7)


def test_a_write_error_is_not_an_input_error():
    """A handler for bad input files must not swallow a failed write, nor the reverse."""
    assert not issubclass(OutputFileError, InputFileError)
    assert not issubclass(InputFileError, OutputFileError)
    assert {OutputFileError, InputFileError} <= set(FILE_ERRORS)
