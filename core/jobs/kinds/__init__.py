"""The job kinds: one module per kind, each with its typed spec, the checks its submit function
makes before anything is queued, the code that runs it, and its `KIND` (`core.jobs.spec.JobKind`).
`core.jobs.registry` finds them: a new kind is a new module here."""
