"""The PEP 517 build backend of ``pegrl``: maturin's, with one change.

When ``cargo`` is not on PATH, maturin's own backend downloads rustup and a Rust toolchain
(about 900 MB, into the user's cache) and compiles with it, silently under pip. pegrl
refuses instead, saying what to install: a toolchain is the user's choice to make, and
pegrl needs Rust >= 1.90 (the newest ``rust-version`` of its locked dependencies), which a
fresh download may or may not match what the rest of the machine uses.

Everything else is maturin's ``maturin`` module, unchanged.
"""

from __future__ import annotations

import os
import shutil
from typing import Any, List, Mapping, Optional

# Set before maturin's module reads it: maturin never installs Rust from here on.
os.environ["MATURIN_NO_INSTALL_RUST"] = "1"

import maturin  # noqa: E402
from maturin import *  # noqa: E402,F401,F403

MESSAGE = (
    "pegrl: cargo (Rust) is not on PATH, and building pegrl's extension needs it.\n"
    "Install Rust >= 1.90 (https://rustup.rs or the system's packages), make sure `cargo --version`\n"
    "works in this shell, and run the install again. pegrl does not download a toolchain itself.\n"
    "A cold release build takes about 7 CPU-minutes (15 minutes measured on a busy 2-core machine);\n"
    "`pip install -v ./python` shows cargo's progress."
)


def _require_cargo() -> None:
    if shutil.which("cargo") is None:
        raise SystemExit(MESSAGE)


def get_requires_for_build_wheel(config_settings: Optional[Mapping[str, Any]] = None) -> List[str]:
    _require_cargo()
    return list(maturin.get_requires_for_build_wheel(config_settings))


def get_requires_for_build_editable(config_settings: Optional[Mapping[str, Any]] = None) -> List[str]:
    _require_cargo()
    return list(maturin.get_requires_for_build_editable(config_settings))


def prepare_metadata_for_build_wheel(metadata_directory: str, config_settings: Optional[Mapping[str, Any]] = None) -> str:
    _require_cargo()
    return str(maturin.prepare_metadata_for_build_wheel(metadata_directory, config_settings))


def prepare_metadata_for_build_editable(metadata_directory: str, config_settings: Optional[Mapping[str, Any]] = None) -> str:
    _require_cargo()
    return str(maturin.prepare_metadata_for_build_editable(metadata_directory, config_settings))


def build_wheel(wheel_directory: str, config_settings: Optional[Mapping[str, Any]] = None, metadata_directory: Optional[str] = None) -> str:
    _require_cargo()
    return str(maturin.build_wheel(wheel_directory, config_settings, metadata_directory))


def build_editable(wheel_directory: str, config_settings: Optional[Mapping[str, Any]] = None, metadata_directory: Optional[str] = None) -> str:
    _require_cargo()
    return str(maturin.build_editable(wheel_directory, config_settings, metadata_directory))
