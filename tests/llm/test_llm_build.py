"""The embedded llama.cpp is built for any x86-64 CPU of the last decade, not this machine's.

The Makefile builds llama-cpp-python with ``GGML_NATIVE=OFF`` and a named feature set
(AVX, AVX2, FMA, F16C, BMI2; no AVX-512, no AMX). A native build on an AVX-512 machine
crashed with SIGSEGV on another CPU; these checks fail if the installed library was built
for the build machine.
"""

from __future__ import annotations

import platform
import shutil
import subprocess
from pathlib import Path

import llama_cpp
import pytest

X86 = platform.machine() in ("x86_64", "AMD64")


def features() -> dict[str, str]:
    """The CPU features the library was compiled with, from llama.cpp's own report."""
    info = llama_cpp.llama_print_system_info().decode()
    pairs = (item.split("=") for item in info.replace("CPU :", "|").split("|") if "=" in item)
    return {name.strip(): value.strip() for name, value in pairs}


@pytest.mark.skipif(not X86, reason="the feature set is named for x86-64 only")
def test_the_library_uses_the_portable_feature_set() -> None:
    compiled = features()
    for wanted in ("AVX", "AVX2", "FMA", "F16C"):
        assert compiled.get(wanted) == "1", compiled
    assert not any(name.startswith(("AVX512", "AMX")) for name in compiled), compiled


@pytest.mark.skipif(not X86 or shutil.which("objdump") is None, reason="needs objdump on x86-64")
def test_no_avx512_instruction_is_in_the_cpu_backend() -> None:
    libs = sorted(Path(llama_cpp.__file__).parent.glob("lib/libggml-cpu*.so"))
    assert libs, "the CPU backend library was not found"
    for lib in libs:
        code = subprocess.run(
            ["objdump", "-d", "--no-show-raw-insn", str(lib)],
            capture_output=True, text=True, check=True,
        ).stdout  # fmt: skip
        assert "%zmm" not in code, f"{lib.name} uses AVX-512 registers"
