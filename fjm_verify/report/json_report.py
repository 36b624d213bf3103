"""certificate.json: the machine-readable certificate (docs/certificate.md).

The JSON is the model's own dump (:meth:`~fjm_verify.results.Certificate.to_json`): keys in
the models' field order, floats as Python reprs, non-finite floats as 'Infinity',
'-Infinity', 'NaN', measurements left out.
"""

from __future__ import annotations

from ..results import Certificate
from . import ReportContext


def render(cert: Certificate, context: ReportContext) -> str:
    """The reporter interface: the certificate as JSON text.

    Parameters
    ----------
    cert
        The certificate.
    context
        Not read: the JSON is the certificate alone.

    Returns
    -------
    str
        :meth:`~fjm_verify.results.Certificate.to_json`: indented by two spaces, ending with
        a newline.
    """
    return cert.to_json()
