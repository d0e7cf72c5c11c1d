"""One module per subcommand; a stage is a plain function of paths and settings."""
