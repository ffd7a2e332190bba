"""The ``dmvsnet`` command. Each subcommand lives in its own module exposing ``register(subparsers)``."""
