"""Report stage: certificate data -> JSON, HTML, PDF, JUnit, markdown (templates only render)."""
