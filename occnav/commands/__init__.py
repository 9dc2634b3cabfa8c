"""One module per `occnav` subcommand; each defines `register(subparsers)`."""
