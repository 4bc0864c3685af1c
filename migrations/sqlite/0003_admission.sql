-- Admission by behaviour (docs/service.md#admission): an uploaded skill is answered only once a
-- worker has shown in the simulator that it passes the library's bar on its own class, or once
-- an operator forces it. Skills stored before this keep being answered.
ALTER TABLE skills ADD COLUMN admission TEXT NOT NULL DEFAULT 'admitted'
    CHECK (admission IN ('pending', 'admitted', 'forced'));
-- The qualification's figures (JSON) once a worker has reported them.
ALTER TABLE skills ADD COLUMN qualification TEXT;
-- Who forced a skill past its qualification, and when (`token <id> at <time>`).
ALTER TABLE skills ADD COLUMN forced_by TEXT;

-- What a job does: fine-tune a base skill for a target, or qualify an uploaded skill.
ALTER TABLE jobs ADD COLUMN kind TEXT NOT NULL DEFAULT 'refine'
    CHECK (kind IN ('refine', 'qualify'));
