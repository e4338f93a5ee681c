"""Identification: fit a robot's parameters to logged runs (``ballbot identify``).

``identify(logs, robot, "body.mass,body.com_height")`` fits the free robot-file fields to the
raw readings of one or more run logs (:mod:`ballbot.logs`) on the package's derived model, by
output error over short windows with :func:`scipy.optimize.least_squares`
(:mod:`ballbot.identification.fit`, ``docs/identification.md``), and gives the fitted robot,
the values with their 95 % intervals and correlations, and a report;
:func:`write_robot_file` writes the identified robot as a robot file whose provenance names
the logs, :func:`report_text` and :func:`plot_identification` show the fit.
"""

from ballbot.identification.fit import (
    MODELS,
    Z95,
    Identification,
    IdentifyOptions,
    identify,
)
from ballbot.identification.output import plot_identification, report_text, write_robot_file
from ballbot.identification.parameters import (
    FreeParameter,
    free_parameter_names,
    get_value,
    parse_free,
    with_values,
)

__all__ = [
    "MODELS", "Z95", "FreeParameter", "Identification", "IdentifyOptions",
    "free_parameter_names", "get_value", "identify", "parse_free", "plot_identification",
    "report_text", "with_values", "write_robot_file",
]
