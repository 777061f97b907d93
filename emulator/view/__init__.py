"""The emulator's live view: the world as plain data (``scene``), a hub that hands snapshots to any number of
browsers without ever holding the world loop up (``hub``), and the page's HTTP/WebSocket server (``http``).
The recording format and the page are described in docs/emulator.md "Live view and recordings"."""
