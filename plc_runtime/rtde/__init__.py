"""RTDE: sans-IO codec, variable catalogue, controller state, asyncio server and client."""
