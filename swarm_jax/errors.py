"""One base class for every input the project refuses, so the CLIs report them alike."""


class SwarmJaxError(ValueError):
    """Bad input, refused before any compute; the message names the key and the rule."""
