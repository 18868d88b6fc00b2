"""Reading YAML with libyaml's C parser where PyYAML was built with it (about four times
faster on a scenario file, which every run, every node process and most tests read), else with
PyYAML's own; the same safe subset of YAML, the same values and errors (``yaml.YAMLError``
with its ``problem_mark``) either way."""

import yaml

SafeLoader = getattr(yaml, 'CSafeLoader', yaml.SafeLoader)


def safe_load(stream):
    """``yaml.safe_load(stream)`` (a str or a text stream), parsed in C when it can be."""
    return yaml.load(stream, Loader=SafeLoader)
