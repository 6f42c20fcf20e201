"""The consoles every command writes to: stderr for progress, logs and errors."""

from rich.console import Console

err_console = Console(stderr=True)
