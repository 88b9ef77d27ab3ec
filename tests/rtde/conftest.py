"""Fixtures of the RTDE tests: ``serve`` starts in-process servers and closes them afterwards."""

from __future__ import annotations

from collections.abc import AsyncIterator

import pytest_asyncio

from tests.rtde.support import ServeFactory, serve_factory


@pytest_asyncio.fixture
async def serve() -> AsyncIterator[ServeFactory]:
    async for factory in serve_factory():
        yield factory
