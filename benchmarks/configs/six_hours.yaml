# Benchmark overlay: the reduced CI DAG (config/ci.yaml: every estimator, two channels, both bands,
# the DWS-bias check, a one-point sweep) at 6 h of data instead of 2 h.
duration: 21600.0
