"""The pipeline's stages as plain functions, the plan that orders them (`plan`) and the
typed results they pass on (`results`); flows wrap each stage's work as Prefect tasks."""
