"""The generated reference pages in docs/ match the code they are generated from."""

from __future__ import annotations

import pytest

from plc_runtime.app import reference
from tests.conftest import ROOT


@pytest.mark.parametrize("name", sorted(reference.PAGES))
def test_generated_page_is_up_to_date(name: str) -> None:
    committed = (ROOT / "docs" / name).read_text(encoding="utf-8")
    assert committed == reference.PAGES[name](), (
        f"docs/{name} is stale: run python -m plc_runtime.app.reference"
    )
