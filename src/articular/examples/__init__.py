"""Built-in examples that need no external data (the README's first command runs one)."""
