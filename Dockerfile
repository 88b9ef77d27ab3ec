# plc-runtime in a container (docs/service.md): the daemon as the entry point, the plant
# interfaces on. Build: docker build -t plc-runtime .
# Run:   docker run --rm -p 30004:30004 -p 8080:8080 -p 4840:4840 -p 5020:5020 plc-runtime
# Ports: 30004 RTDE, 8080 HMI and /metrics, 4840 OPC UA, 5020 Modbus TCP.
FROM python:3.11-slim

RUN useradd --system --create-home --home-dir /var/lib/plc-runtime plc-runtime
WORKDIR /opt/plc-runtime
COPY pyproject.toml README.md ./
COPY plc_runtime ./plc_runtime
COPY configs ./configs
RUN pip install --no-cache-dir '.[hmi,opcua,modbus]'

USER plc-runtime
WORKDIR /var/lib/plc-runtime
EXPOSE 30004 8080 4840 5020
# In a container the interfaces listen on all addresses; the published ports decide who reaches them.
# RTDE accepts only the allow-listed client addresses: docker's bridge networks here; narrow it to the plant's.
ENTRYPOINT ["plc-runtime", "run", "/opt/plc-runtime/configs/cell.yaml", "--set", "rtde.host=0.0.0.0", \
            "--set", "rtde.allowed_clients=[\"127.0.0.0/8\", \"172.16.0.0/12\"]", \
            "--journal", "/var/lib/plc-runtime/journal.jsonl", "--log", "json", \
            "--hmi", "0.0.0.0:8080", "--opcua", "opc.tcp://0.0.0.0:4840", "--modbus", "0.0.0.0:5020"]
