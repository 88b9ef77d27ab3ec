"""PSENscan safety laser scanners over UDP: the codec, the device the scan reads, the asyncio transport."""
