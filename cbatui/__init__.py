"""The terminal side of cba-teach: the Textual teaching app and the ``cbatui`` command line."""
