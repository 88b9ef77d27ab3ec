"""The plant's windows into a running daemon (docs/ops.md): the web HMI, Prometheus metrics, OPC UA,
Modbus TCP and the systemd notify protocol, all on the daemon's asyncio side, reading only what
the scan publishes."""
