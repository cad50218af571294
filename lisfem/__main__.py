"""``python -m lisfem``: the ``lisfem`` command (:func:`lisfem.cli.console_main`)."""

if __name__ == "__main__":
    from lisfem.cli import console_main
    console_main()
