"""Backends: what the controller drives. One protocol (`base.Backend`), one implementation per rig."""
