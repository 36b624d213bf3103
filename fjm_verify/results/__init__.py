"""The certificate as typed data: the one contract between the stages and every reporter.

Each model below is one part of ``certificate.json``; docs/certificate.md describes the
fields, and ``fjm-verify schema --certificate`` prints the JSON Schema generated from these
classes. The pipeline fills a :class:`Certificate`; the reporters (JSON, HTML, PDF, table,
JUnit, markdown, annotations) and the gate read that object, never a dict.

**Numbers.** Every float field is a :data:`Real`: in JSON a number when finite, else one of
the strings ``"Infinity"``, ``"-Infinity"`` or ``"NaN"`` (:func:`encode_real`, the only
float serialiser of the certificate). ``null`` means *not computed / not applicable*, never
infinity. Reading accepts the same strings (and ``"inf"``, as schema 2 wrote it).

**Measurements.** Wall times are fields with ``exclude=True``: they exist on the object for
``--timings`` and benchmarks, and never reach the JSON, so that the same spec and seed give
the same file apart from ``provenance.timestamp``.

One module per part: :mod:`.base` (the base model, the number types, the evidence
vocabulary), :mod:`.region` (spec, coverage, provenance), :mod:`.constants`, :mod:`.checks`,
:mod:`.bounding`, :mod:`.designs` (Lyapunov designs, synthesis, gain search),
:mod:`.simulation`, :mod:`.figures`, :mod:`.certificate` (the Certificate, its schema,
reading schema 2, the JSON Schema). Every name is importable from ``fjm_verify.results``.
"""

from __future__ import annotations

from .base import (  # noqa: F401
    CHECK_EVIDENCE,
    EVIDENCE_LEVELS,
    NON_FINITE,
    CheckEvidence,
    Count,
    Evidence,
    Matrix,
    Measure,
    Model,
    Real,
    Series,
    Values,
    Vector,
    encode_real,
)
from .bounding import (  # noqa: F401
    Bounding,
    BoundingCheck,
    RhoDescription,
    Soundness,
)
from .certificate import (  # noqa: F401
    PARTS,
    PREVIOUS_SCHEMA,
    SCHEMA,
    Certificate,
    certificate_schema,
    upgrade,
    weakest_evidence,
)
from .checks import (  # noqa: F401
    Check,
    Relation,
    check,
)
from .constants import (  # noqa: F401
    Bracket,
    Constant,
    Constants,
    RepairNominal,
    RhoK,
    RhoKForms,
    Witness,
)
from .design_search import DesignCandidate, DesignSearch  # noqa: F401
from .designs import (  # noqa: F401
    Condition54,
    Coupling,
    Design,
    GainBudget,
    GainSearch,
    GainSet,
    JointBound,
    NotRun,
    ReachingCurve,
    RecheckInfo,
    Repair54,
    Roundoff,
    SolverInfo,
    SpecifiedDesign,
    SynthesisedDesign,
    UniformBound,
)
from .figures import (  # noqa: F401
    ComparisonFigure,
    Figures,
    LambdaMinD,
    Trace,
    VCase,
    VFigure,
    ViolationFigure,
    WorstZ,
    ZCase,
)
from .region import (  # noqa: F401
    PROVENANCE_PACKAGES,
    Coverage,
    InitialSet,
    OperatingSet,
    ParameterRange,
    Provenance,
    ScenarioBound,
    ScenarioSample,
    SpecRef,
    UrdfRef,
)
from .simulation import (  # noqa: F401
    BaselineComparison,
    Confirmed,
    Finding,
    GuaranteeInfo,
    IntegratorRun,
    IntegratorSettings,
    MonitorResult,
    Monitors,
    Performance,
    Piecewise,
    ScenarioMethod,
    SearchSettings,
    Signal,
    Simulation,
    Sinusoids,
    State,
    Steps,
    Uub,
    VariantComparison,
    WorstCase,
)
