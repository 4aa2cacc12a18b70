"""Adapters that move a ``Node``'s datagrams: asyncio UDP and an in-memory lockstep network."""
