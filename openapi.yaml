openapi: 3.1.0
info:
  title: skillgraph
  description: 'Skill-graph service: robot teams send an environment and a task as feature vectors and get ranked skill scores and a decision (select one skill, blend several, or refine). Operators upload and retire skills and retrain the graph; queries are never blocked by training. Every error is `application/problem+json` (RFC 9457).'
  license:
    name: MIT
  version: 0.1.0
paths:
  /healthz:
    get:
      tags:
      - operations
      summary: The process is up and answering.
      operationId: healthz
      responses:
        '200':
          description: Alive
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/Health'
        default:
          $ref: '#/components/responses/Problem'
  /metrics:
    get:
      tags:
      - operations
      summary: |-
        Prometheus metrics: requests and latencies per route, decisions by kind, training runs,
        active model version.
      operationId: metrics
      responses:
        '200':
          description: Prometheus text exposition
          content:
            text/plain:
              schema:
                type: string
        default:
          $ref: '#/components/responses/Problem'
  /openapi.yaml:
    get:
      tags:
      - operations
      summary: This API's OpenAPI 3.1 document.
      operationId: openapi
      responses:
        '200':
          description: The OpenAPI document
          content:
            application/yaml:
              schema:
                type: string
        default:
          $ref: '#/components/responses/Problem'
  /readyz:
    get:
      tags:
      - operations
      summary: 'Ready to answer queries: a graph model is active and the database answers.'
      operationId: readyz
      responses:
        '200':
          description: Ready
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/Readiness'
        '503':
          description: Not ready yet (first training) or the database is unavailable
          headers:
            retry-after:
              schema:
                type: integer
                format: int32
                minimum: 0
              description: Seconds to wait
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        default:
          $ref: '#/components/responses/Problem'
  /v1/act:
    post:
      tags:
      - query
      summary: Actions of a selected or blended decision for a batch of observations.
      operationId: act
      requestBody:
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/ActRequest'
        required: true
      responses:
        '200':
          description: One action row per observation row
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ActResponse'
        '401':
          $ref: '#/components/responses/Problem'
        '404':
          description: A named skill does not exist or has no weights
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '422':
          description: Invalid observations, weights or query (the field is named)
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '429':
          description: Over the rate limit
          headers:
            retry-after:
              schema:
                type: integer
                format: int32
                minimum: 0
              description: Seconds to wait
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '503':
          description: A query was sent and no graph model is active yet
          headers:
            retry-after:
              schema:
                type: integer
                format: int32
                minimum: 0
              description: Seconds to wait
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        default:
          $ref: '#/components/responses/Problem'
      security:
      - {}
      - bearer: []
  /v1/environments:
    get:
      tags:
      - schema
      summary: Every environment class, in the order they were added.
      operationId: environments
      responses:
        '200':
          description: Environment classes
          content:
            application/json:
              schema:
                type: array
                items:
                  $ref: '#/components/schemas/EnvClassView'
        '401':
          $ref: '#/components/responses/Problem'
        default:
          $ref: '#/components/responses/Problem'
      security:
      - {}
      - bearer: []
  /v1/graph:
    get:
      tags:
      - graph
      summary: The active model, whether it is stale, and the run in progress.
      operationId: status
      responses:
        '200':
          description: Graph status
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/GraphStatusView'
        '401':
          $ref: '#/components/responses/Problem'
        default:
          $ref: '#/components/responses/Problem'
      security:
      - {}
      - bearer: []
  /v1/graph/runs:
    get:
      tags:
      - graph
      summary: Training runs, newest first.
      operationId: runs
      parameters:
      - name: limit
        in: query
        description: Page size, 1–500 (default 50).
        required: false
        schema:
          type: integer
          minimum: 0
      - name: offset
        in: query
        required: false
        schema:
          type: integer
          minimum: 0
      responses:
        '200':
          description: One page of runs
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/RunPage'
        '400':
          description: Bad query parameter
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '401':
          $ref: '#/components/responses/Problem'
        '422':
          description: Page size out of range
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        default:
          $ref: '#/components/responses/Problem'
      security:
      - {}
      - bearer: []
  /v1/graph/runs/{id}:
    get:
      tags:
      - graph
      summary: One run with its progress and loss curve (live while it runs).
      operationId: run
      parameters:
      - name: id
        in: path
        description: Run id
        required: true
        schema:
          type: integer
          format: int64
      responses:
        '200':
          description: The run
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/RunView'
        '401':
          $ref: '#/components/responses/Problem'
        '404':
          description: No such run
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        default:
          $ref: '#/components/responses/Problem'
      security:
      - {}
      - bearer: []
  /v1/graph/train:
    post:
      tags:
      - graph
      summary: Starts a training run on the current library; queries keep using the active version.
      operationId: train
      requestBody:
        description: '`{}` trains with the configured protocol'
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/TrainRequest'
        required: true
      responses:
        '202':
          description: Run started
          headers:
            location:
              schema:
                type: string
              description: URL of the run
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/TrainAccepted'
        '401':
          $ref: '#/components/responses/Problem'
        '403':
          $ref: '#/components/responses/Problem'
        '409':
          description: A run is in progress, or the library cannot be trained
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '422':
          description: Invalid training settings
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        default:
          $ref: '#/components/responses/Problem'
      security:
      - bearer: []
  /v1/graph/versions:
    get:
      tags:
      - graph
      summary: Stored model versions, newest first.
      operationId: versions
      parameters:
      - name: limit
        in: query
        description: Page size, 1–500 (default 50).
        required: false
        schema:
          type: integer
          minimum: 0
      - name: offset
        in: query
        required: false
        schema:
          type: integer
          minimum: 0
      responses:
        '200':
          description: One page of versions
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/VersionPage'
        '400':
          description: Bad query parameter
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '401':
          $ref: '#/components/responses/Problem'
        '422':
          description: Page size out of range
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        default:
          $ref: '#/components/responses/Problem'
      security:
      - {}
      - bearer: []
  /v1/graph/versions/{version}:
    get:
      tags:
      - graph
      summary: One model version.
      operationId: version
      parameters:
      - name: version
        in: path
        description: Model version
        required: true
        schema:
          type: string
      responses:
        '200':
          description: The version
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ModelVersionView'
        '401':
          $ref: '#/components/responses/Problem'
        '404':
          description: No such version
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        default:
          $ref: '#/components/responses/Problem'
      security:
      - {}
      - bearer: []
  /v1/graph/versions/{version}/activate:
    post:
      tags:
      - graph
      summary: Makes a stored version the one that answers queries (atomic swap).
      operationId: activate
      parameters:
      - name: version
        in: path
        description: Model version
        required: true
        schema:
          type: string
      responses:
        '200':
          description: The now active version
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ModelVersionView'
        '401':
          $ref: '#/components/responses/Problem'
        '403':
          $ref: '#/components/responses/Problem'
        '404':
          description: No such version
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        default:
          $ref: '#/components/responses/Problem'
      security:
      - bearer: []
  /v1/jobs:
    get:
      tags:
      - jobs
      summary: Refine jobs, newest first.
      operationId: list
      parameters:
      - name: status
        in: query
        description: Only jobs in this state.
        required: false
        schema:
          type: string
          enum:
          - queued
          - running
          - succeeded
          - failed
          - cancelled
      - name: limit
        in: query
        description: Page size, 1–500 (default 50).
        required: false
        schema:
          type: integer
          minimum: 0
      - name: offset
        in: query
        required: false
        schema:
          type: integer
          minimum: 0
      responses:
        '200':
          description: One page of jobs
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/JobPage'
        '400':
          description: Bad query parameter
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '401':
          $ref: '#/components/responses/Problem'
        '422':
          description: Page size out of range
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        default:
          $ref: '#/components/responses/Problem'
      security:
      - {}
      - bearer: []
  /v1/jobs/claim:
    post:
      tags:
      - jobs
      summary: 'Worker protocol: leases the oldest queued job (204 when there is none).'
      operationId: claim
      requestBody:
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/ClaimRequest'
        required: true
      responses:
        '200':
          description: A job and its lease
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ClaimResponse'
        '204':
          description: No job is queued
        '401':
          $ref: '#/components/responses/Problem'
        '403':
          $ref: '#/components/responses/Problem'
        '422':
          description: Invalid worker name
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        default:
          $ref: '#/components/responses/Problem'
      security:
      - bearer: []
  /v1/jobs/{id}:
    get:
      tags:
      - jobs
      summary: 'One job: status, lease, progress and the reward curve so far.'
      operationId: get
      parameters:
      - name: id
        in: path
        description: Job id
        required: true
        schema:
          type: integer
          format: int64
      responses:
        '200':
          description: The job
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/JobView'
        '401':
          $ref: '#/components/responses/Problem'
        '404':
          description: No such job
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        default:
          $ref: '#/components/responses/Problem'
      security:
      - {}
      - bearer: []
  /v1/jobs/{id}/cancel:
    post:
      tags:
      - jobs
      summary: Cancels a queued or running job; its worker stops at the next heartbeat. Idempotent.
      operationId: cancel
      parameters:
      - name: id
        in: path
        description: Job id
        required: true
        schema:
          type: integer
          format: int64
      responses:
        '200':
          description: The cancelled job
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/JobView'
        '401':
          $ref: '#/components/responses/Problem'
        '403':
          $ref: '#/components/responses/Problem'
        '404':
          description: No such job
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '409':
          description: The job has finished
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        default:
          $ref: '#/components/responses/Problem'
      security:
      - bearer: []
  /v1/jobs/{id}/complete:
    post:
      tags:
      - jobs
      summary: |-
        Worker protocol: delivers the fine-tuned skill; it joins the library and the job succeeds in
        one transaction. Repeating a completion with the same lease returns the same result.
      operationId: complete
      parameters:
      - name: id
        in: path
        description: Job id
        required: true
        schema:
          type: integer
          format: int64
      requestBody:
        content:
          multipart/form-data:
            schema:
              $ref: '#/components/schemas/CompletionForm'
        required: true
      responses:
        '200':
          description: The job and the skill it added
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/CompletionResponse'
        '401':
          $ref: '#/components/responses/Problem'
        '403':
          $ref: '#/components/responses/Problem'
        '404':
          description: No such job
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '409':
          description: The lease is no longer valid, or the job is not running
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '413':
          description: Body over the size limit
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '415':
          description: Not multipart/form-data
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '422':
          description: Invalid result or weights (the field is named)
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        default:
          $ref: '#/components/responses/Problem'
      security:
      - bearer: []
  /v1/jobs/{id}/fail:
    post:
      tags:
      - jobs
      summary: 'Worker protocol: records why the job could not be finished. Idempotent.'
      operationId: fail
      parameters:
      - name: id
        in: path
        description: Job id
        required: true
        schema:
          type: integer
          format: int64
      requestBody:
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/FailRequest'
        required: true
      responses:
        '200':
          description: The failed job
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/JobView'
        '401':
          $ref: '#/components/responses/Problem'
        '403':
          $ref: '#/components/responses/Problem'
        '404':
          description: No such job
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '409':
          description: The lease is no longer valid, or the job has succeeded
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '422':
          description: Empty or overlong reason
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        default:
          $ref: '#/components/responses/Problem'
      security:
      - bearer: []
  /v1/jobs/{id}/heartbeat:
    post:
      tags:
      - jobs
      summary: 'Worker protocol: extends the lease and records progress.'
      operationId: heartbeat
      parameters:
      - name: id
        in: path
        description: Job id
        required: true
        schema:
          type: integer
          format: int64
      requestBody:
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/HeartbeatRequest'
        required: true
      responses:
        '200':
          description: 'Lease extended (or the job was cancelled: `continue` is false)'
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/HeartbeatResponse'
        '401':
          $ref: '#/components/responses/Problem'
        '403':
          $ref: '#/components/responses/Problem'
        '404':
          description: No such job
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '409':
          description: The lease is no longer valid, or the job has finished
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '422':
          description: Invalid progress
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        default:
          $ref: '#/components/responses/Problem'
      security:
      - bearer: []
  /v1/jobs/{id}/qualification:
    post:
      tags:
      - jobs
      summary: |-
        Worker protocol: reports a qualify job's figures. The service checks them against the
        library's bar at the job's target; a skill that passes is admitted and the graph retrained
        with it. Repeating the report with the same lease returns the same result.
      operationId: qualification
      parameters:
      - name: id
        in: path
        description: Job id
        required: true
        schema:
          type: integer
          format: int64
      requestBody:
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/QualificationRequest'
        required: true
      responses:
        '200':
          description: The job and the qualified skill
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/CompletionResponse'
        '401':
          $ref: '#/components/responses/Problem'
        '403':
          $ref: '#/components/responses/Problem'
        '404':
          description: No such job
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '409':
          description: Not a qualify job, the lease is no longer valid, or the job is not running
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '422':
          description: Invalid figures (the field is named)
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        default:
          $ref: '#/components/responses/Problem'
      security:
      - bearer: []
  /v1/query:
    post:
      tags:
      - query
      summary: Ranks the skills for an environment + task and decides select / blend / refine.
      operationId: query
      requestBody:
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/QueryRequest'
        required: true
      responses:
        '200':
          description: Ranking and decision
          headers:
            x-model-version:
              schema:
                type: string
              description: The model version that answered
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/QueryResponse'
        '401':
          $ref: '#/components/responses/Problem'
        '422':
          description: Invalid query (the field is named)
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '429':
          description: Over the rate limit
          headers:
            retry-after:
              schema:
                type: integer
                format: int32
                minimum: 0
              description: Seconds to wait
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '503':
          description: No graph model is active yet
          headers:
            retry-after:
              schema:
                type: integer
                format: int32
                minimum: 0
              description: Seconds to wait
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        default:
          $ref: '#/components/responses/Problem'
      security:
      - {}
      - bearer: []
  /v1/query/batch:
    post:
      tags:
      - query
      summary: Answers many queries with one model version (encoders run once for the whole batch).
      operationId: query_batch
      requestBody:
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/BatchRequest'
        required: true
      responses:
        '200':
          description: One answer per query, in order
          headers:
            x-model-version:
              schema:
                type: string
              description: The model version that answered
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/BatchResponse'
        '401':
          $ref: '#/components/responses/Problem'
        '422':
          description: A query is invalid (`queries[i].<field>`) or the batch is too large
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '429':
          description: Over the rate limit
          headers:
            retry-after:
              schema:
                type: integer
                format: int32
                minimum: 0
              description: Seconds to wait
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '503':
          description: No graph model is active yet
          headers:
            retry-after:
              schema:
                type: integer
                format: int32
                minimum: 0
              description: Seconds to wait
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        default:
          $ref: '#/components/responses/Problem'
      security:
      - {}
      - bearer: []
  /v1/schema:
    get:
      tags:
      - schema
      summary: 'The feature schema: environment features and task families.'
      operationId: get_schema
      responses:
        '200':
          description: The feature schema
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/SchemaView'
        '401':
          $ref: '#/components/responses/Problem'
        default:
          $ref: '#/components/responses/Problem'
      security:
      - {}
      - bearer: []
  /v1/schema/families:
    post:
      tags:
      - schema
      summary: Adds a task family (the graph learns it at the next retrain).
      operationId: add_family
      requestBody:
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/FamilyView'
        required: true
      responses:
        '201':
          description: The schema with the new family
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/SchemaView'
        '401':
          $ref: '#/components/responses/Problem'
        '403':
          $ref: '#/components/responses/Problem'
        '409':
          description: A family with this name exists
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '422':
          description: Invalid family (the field is named)
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        default:
          $ref: '#/components/responses/Problem'
      security:
      - bearer: []
  /v1/skills:
    get:
      tags:
      - skills
      summary: Lists skills, filtered and paged, in the order they were added.
      operationId: list
      parameters:
      - name: status
        in: query
        description: '`active` (default), `retired` or `all`.'
        required: false
        schema:
          type: string
          enum:
          - active
          - retired
          - all
      - name: family
        in: query
        required: false
        schema:
          type: string
      - name: environment
        in: query
        description: Environment class name.
        required: false
        schema:
          type: string
      - name: task
        in: query
        description: Task class name.
        required: false
        schema:
          type: string
      - name: has_weights
        in: query
        required: false
        schema:
          type: boolean
      - name: limit
        in: query
        description: Page size, 1–500 (default 50).
        required: false
        schema:
          type: integer
          minimum: 0
      - name: offset
        in: query
        required: false
        schema:
          type: integer
          minimum: 0
      responses:
        '200':
          description: One page of skills
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/SkillPage'
        '400':
          description: Bad query parameter
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '401':
          $ref: '#/components/responses/Problem'
        '422':
          description: Page size out of range
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        default:
          $ref: '#/components/responses/Problem'
      security:
      - {}
      - bearer: []
    post:
      tags:
      - skills
      summary: |-
        Uploads a skill: metadata, safetensors weights (shape-checked against obs/act dims) and an
        optional reward curve, stored in one transaction. The skill is `pending` (listed, not
        answered) until a worker's qualification in the simulator passes the library's bar at its
        class, unless the metadata forces it.
      operationId: upload
      requestBody:
        content:
          multipart/form-data:
            schema:
              $ref: '#/components/schemas/SkillUploadForm'
        required: true
      responses:
        '201':
          description: The stored skill
          headers:
            location:
              schema:
                type: string
              description: URL of the new skill
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/SkillView'
        '401':
          $ref: '#/components/responses/Problem'
        '403':
          $ref: '#/components/responses/Problem'
        '409':
          description: A skill or class with this name exists
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '413':
          description: Body over the size limit
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '415':
          description: Not multipart/form-data
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '422':
          description: Invalid metadata or weights (the field is named)
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        default:
          $ref: '#/components/responses/Problem'
      security:
      - bearer: []
  /v1/skills/{name}:
    get:
      tags:
      - skills
      summary: One skill's metadata.
      operationId: get
      parameters:
      - name: name
        in: path
        description: Skill name
        required: true
        schema:
          type: string
      responses:
        '200':
          description: The skill
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/SkillView'
        '401':
          $ref: '#/components/responses/Problem'
        '404':
          description: No such skill
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        default:
          $ref: '#/components/responses/Problem'
      security:
      - {}
      - bearer: []
  /v1/skills/{name}/curve:
    get:
      tags:
      - skills
      summary: The skill's training reward curve (CSV).
      operationId: curve
      parameters:
      - name: name
        in: path
        description: Skill name
        required: true
        schema:
          type: string
      responses:
        '200':
          description: The curve
          content:
            text/csv:
              schema:
                type: string
        '401':
          $ref: '#/components/responses/Problem'
        '404':
          description: No such skill, or no curve stored
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        default:
          $ref: '#/components/responses/Problem'
      security:
      - {}
      - bearer: []
  /v1/skills/{name}/force:
    post:
      tags:
      - skills
      summary: |-
        Forces a pending skill into the library without (or against) its qualification; logged and
        shown with the skill as `admission.forced_by`.
      operationId: force
      parameters:
      - name: name
        in: path
        description: Skill name
        required: true
        schema:
          type: string
      responses:
        '200':
          description: The forced skill
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/SkillView'
        '401':
          $ref: '#/components/responses/Problem'
        '403':
          $ref: '#/components/responses/Problem'
        '404':
          description: No such skill
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '409':
          description: The skill is not pending
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        default:
          $ref: '#/components/responses/Problem'
      security:
      - bearer: []
  /v1/skills/{name}/retire:
    post:
      tags:
      - skills
      summary: 'Retires a skill: it leaves the library and the graph at the next retrain; idempotent.'
      operationId: retire
      parameters:
      - name: name
        in: path
        description: Skill name
        required: true
        schema:
          type: string
      responses:
        '200':
          description: The retired skill
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/SkillView'
        '401':
          $ref: '#/components/responses/Problem'
        '403':
          $ref: '#/components/responses/Problem'
        '404':
          description: No such skill
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '409':
          description: The last active skill cannot be retired
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        default:
          $ref: '#/components/responses/Problem'
      security:
      - bearer: []
  /v1/skills/{name}/weights:
    get:
      tags:
      - skills
      summary: The skill's safetensors weights.
      operationId: weights
      parameters:
      - name: name
        in: path
        description: Skill name
        required: true
        schema:
          type: string
      responses:
        '200':
          description: The safetensors file
          headers:
            etag:
              schema:
                type: string
              description: Quoted SHA-256 of the bytes
          content:
            application/octet-stream:
              schema:
                type: array
                items:
                  type: integer
                  format: int32
                  minimum: 0
        '401':
          $ref: '#/components/responses/Problem'
        '404':
          description: No such skill, or the skill has no weights (the detail says why)
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        default:
          $ref: '#/components/responses/Problem'
      security:
      - {}
      - bearer: []
  /v1/tasks:
    get:
      tags:
      - schema
      summary: Every task class, in the order they were added.
      operationId: tasks
      responses:
        '200':
          description: Task classes
          content:
            application/json:
              schema:
                type: array
                items:
                  $ref: '#/components/schemas/TaskClassView'
        '401':
          $ref: '#/components/responses/Problem'
        default:
          $ref: '#/components/responses/Problem'
      security:
      - {}
      - bearer: []
  /v1/tokens:
    get:
      tags:
      - tokens
      summary: Every stored token, oldest first.
      operationId: list
      responses:
        '200':
          description: The tokens
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/TokenList'
        '401':
          $ref: '#/components/responses/Problem'
        '403':
          $ref: '#/components/responses/Problem'
        default:
          $ref: '#/components/responses/Problem'
      security:
      - bearer: []
  /v1/tokens/{id}/revoke:
    post:
      tags:
      - tokens
      summary: 'Revokes a token: its next request is refused with 401. Idempotent.'
      operationId: revoke
      parameters:
      - name: id
        in: path
        description: Token id
        required: true
        schema:
          type: integer
          format: int64
      responses:
        '200':
          description: The revoked token
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/TokenView'
        '401':
          $ref: '#/components/responses/Problem'
        '403':
          $ref: '#/components/responses/Problem'
        '404':
          description: No such token
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        default:
          $ref: '#/components/responses/Problem'
      security:
      - bearer: []
components:
  schemas:
    ActDecision:
      type: object
      description: 'Which skills act: a query decides, or the caller names them.'
      required:
      - skills
      properties:
        skills:
          type: array
          items:
            $ref: '#/components/schemas/MemberView'
          description: The skills and their weights (summing to 1), e.g. a blend decision's `skills`.
      additionalProperties: false
    ActRequest:
      type: object
      description: 'Body of `POST /v1/act`: `observations` and exactly one of `query` and `decision`.'
      required:
      - observations
      properties:
        decision:
          oneOf:
          - type: 'null'
          - $ref: '#/components/schemas/ActDecision'
        observations:
          type: array
          items:
            type: array
            items:
              type: number
              format: double
          description: |-
            One observation row per agent, each of the skills' observation size (28 for the paper's
            families, laid out as the simulator does).
        query:
          oneOf:
          - type: 'null'
          - $ref: '#/components/schemas/QueryRequest'
            description: 'Answer this query and act with its decision (for `refine`: the base skill).'
      additionalProperties: false
      example:
        decision:
          skills:
          - skill: floc_3_fixed
            weight: 1.0
        observations:
        - - 0.1
          - 0.0
          - 0.2
          - -0.1
          - 0.0
          - 0.0
          - 0.0
          - 0.0
          - 0.0
          - 0.0
          - 0.0
          - 0.0
          - 0.0
          - 0.0
          - 0.0
          - 0.0
          - 0.0
          - 0.0
          - 0.0
          - 0.0
          - 0.0
          - 0.0
          - 0.0
          - 0.0
          - 0.0
          - 0.0
          - 0.0
          - 0.0
    ActResponse:
      type: object
      required:
      - actions
      - skills
      - obs_dim
      - act_dim
      properties:
        act_dim:
          type: integer
          minimum: 0
        actions:
          type: array
          items:
            type: array
            items:
              type: number
              format: double
          description: One action row per observation row.
        obs_dim:
          type: integer
          minimum: 0
        query:
          oneOf:
          - type: 'null'
          - $ref: '#/components/schemas/QueryResponse'
            description: The query's answer when the request carried a query.
        skills:
          type: array
          items:
            $ref: '#/components/schemas/MemberView'
          description: The skills that acted and their weights.
    AdmissionStateView:
      type: string
      description: Whether the graph may answer a skill (docs/service.md#admission).
      enum:
      - pending
      - admitted
      - forced
    AdmissionView:
      type: object
      required:
      - state
      properties:
        forced_by:
          type:
          - string
          - 'null'
          description: Who forced the skill, and when.
        qualification:
          type:
          - object
          - 'null'
        state:
          $ref: '#/components/schemas/AdmissionStateView'
    AtlasCellView:
      type: object
      description: An outcome-atlas cell the expected figures were interpolated from.
      required:
      - task
      - weight
      properties:
        task:
          type: array
          items:
            type: number
            format: double
          description: The cell's task features (the family's order).
        weight:
          type: number
          format: double
          description: Its interpolation weight (the weights sum to 1).
    BatchRequest:
      type: object
      description: A batch of queries, answered by one model version.
      required:
      - queries
      properties:
        queries:
          type: array
          items:
            $ref: '#/components/schemas/QueryRequest'
      additionalProperties: false
    BatchResponse:
      type: object
      description: Answers of a batch, in request order.
      required:
      - model_version
      - results
      properties:
        model_version:
          type: string
        results:
          type: array
          items:
            $ref: '#/components/schemas/QueryResponse'
    ClaimRequest:
      type: object
      description: Body of `POST /v1/jobs/claim`.
      required:
      - worker
      properties:
        worker:
          type: string
          description: A name for the claiming worker (shown as the lease owner).
      additionalProperties: false
      example:
        worker: host-1/worker-0
    ClaimResponse:
      type: object
      description: A job leased to the caller.
      required:
      - job
      - lease_token
      - lease_seconds
      - base_weights
      properties:
        base_weights:
          type: string
          description: Where to download the base skill's weights.
        job:
          $ref: '#/components/schemas/JobView'
        lease_seconds:
          type: number
          format: double
          description: Send a heartbeat at least this often to keep the lease.
        lease_token:
          type: string
          description: Present it with every heartbeat, completion or failure of this job.
    CompletionForm:
      type: object
      description: The multipart body of `POST /v1/jobs/{id}/complete`.
      required:
      - result
      - weights
      properties:
        curve:
          type:
          - string
          - 'null'
          description: Fine-tuning reward curve as CSV.
        result:
          type: string
          description: 'JSON: [`CompletionResult`].'
          contentMediaType: application/json
        weights:
          type: string
          format: binary
          description: Safetensors skill file (actor and critic) with the base skill's dimensions.
          contentMediaType: application/octet-stream
    CompletionResponse:
      type: object
      required:
      - job
      - skill
      properties:
        job:
          $ref: '#/components/schemas/JobView'
        skill:
          $ref: '#/components/schemas/SkillView'
          description: The skill the job added to the library.
    DecisionKindView:
      type: string
      enum:
      - select
      - blend
      - refine
    DecisionView:
      type: object
      required:
      - kind
      - skills
      - excluded
      - base
      - reason
      properties:
        base:
          type: string
          description: The top-scoring skill.
        excluded:
          type: array
          items:
            $ref: '#/components/schemas/ExcludedView'
          description: Blend candidates that were left out, and why.
        kind:
          $ref: '#/components/schemas/DecisionKindView'
        reason:
          type: string
        skills:
          type: array
          items:
            $ref: '#/components/schemas/MemberView'
          description: The skills to run and their weights; for `refine`, what to use meanwhile (the base skill).
    EnvClassView:
      type: object
      required:
      - name
      - features
      properties:
        features:
          type: object
          description: Feature name → number, `[lo, hi]` range or category label
          additionalProperties:
            oneOf:
            - type: number
            - type: array
              items:
                type: number
              maxItems: 2
              minItems: 2
            - type: string
        name:
          type: string
    ExcludedView:
      type: object
      required:
      - skill
      - score
      - reason
      properties:
        reason:
          type: string
        score:
          type: number
          format: double
        skill:
          type: string
    ExpectedView:
      type: object
      description: |-
        What the acting skill (or blend) is expected to do at the query, from the outcome atlas
        (docs/answers.md): measured figures interpolated between grid cells, no simulation.
      required:
      - metrics
      - cells
      - misses_bar
      properties:
        cells:
          type: array
          items:
            $ref: '#/components/schemas/AtlasCellView'
        metrics:
          type: object
        misses_bar:
          type: boolean
          description: The expected figures miss the library's bar.
    FailRequest:
      type: object
      description: Body of `POST /v1/jobs/{id}/fail`.
      required:
      - lease_token
      - reason
      properties:
        lease_token:
          type: string
        reason:
          type: string
          description: Why the job could not be finished.
      additionalProperties: false
    FamilyView:
      type: object
      description: A task family and its ordered features (the positional vector order).
      required:
      - name
      - features
      properties:
        features:
          type: array
          items:
            $ref: '#/components/schemas/FeatureView'
        name:
          type: string
      additionalProperties: false
      example:
        features:
        - margin_weight: 0.0
          max: 10.0
          min: 0.0
          name: v_max
          tolerance: 0.05
          unit: m/s
        - margin_weight: 5.0
          max: 5.0
          min: 0.0
          min_exclusive: true
          name: spacing
          norm:
          - 0.2
          - 1.0
          tolerance: 0.05
          unit: m
        name: formation
    FeatureView:
      type: object
      description: One named feature of the environment or of a task family.
      required:
      - name
      - min
      - max
      - tolerance
      - margin_weight
      properties:
        categories:
          type:
          - object
          - 'null'
          description: Category label → numeric code, for categorical features.
          additionalProperties:
            type: number
            format: double
          propertyNames:
            type: string
        margin_weight:
          type: number
          format: double
          description: Weight of this feature in the soft-sample margin.
        max:
          type: number
          format: double
          description: 'Upper end of the feature''s domain: values above (or equal, if `max_exclusive`) are rejected.'
        max_exclusive:
          type: boolean
        min:
          type: number
          format: double
          description: 'Lower end of the feature''s domain: values below (or equal, if `min_exclusive`) are rejected.'
        min_exclusive:
          type: boolean
        name:
          type: string
        norm:
          type:
          - array
          - 'null'
          items:
            type: number
            format: double
          description: '`[lo, hi]` mapped onto [0, 1] for the encoders and margins (default: `[min, max]`).'
        tolerance:
          type: number
          format: double
          description: Half-width given to a bare class value, and slack of the blend span guard.
        unit:
          type:
          - string
          - 'null'
      additionalProperties: false
    GraphStatusView:
      type: object
      required:
      - ready
      - library_fingerprint
      - stale
      - active_skills
      - retrain
      properties:
        active:
          oneOf:
          - type: 'null'
          - $ref: '#/components/schemas/ModelVersionView'
        active_skills:
          type: integer
          minimum: 0
        active_version:
          type:
          - string
          - 'null'
          description: The version that answers queries.
        library_fingerprint:
          type: string
          description: Fingerprint of the current library.
        ready:
          type: boolean
          description: 'A model is active: queries are answered.'
        retrain:
          $ref: '#/components/schemas/RetrainView'
          description: When the graph is retrained after library changes.
        stale:
          type: boolean
          description: The active model was trained on another library (a retrain is due).
        training:
          oneOf:
          - type: 'null'
          - $ref: '#/components/schemas/TrainingView'
    Health:
      type: object
      required:
      - status
      properties:
        status:
          type: string
          description: Always `ok`.
    HeartbeatRequest:
      type: object
      description: Body of `POST /v1/jobs/{id}/heartbeat`.
      required:
      - lease_token
      - progress
      properties:
        lease_token:
          type: string
        progress:
          type: object
      additionalProperties: false
      example:
        lease_token: sg_…
        progress:
          episode: 40
          episodes: 450
          reward: -12.5
    HeartbeatResponse:
      type: object
      required:
      - job
      - continue
      properties:
        continue:
          type: boolean
          description: '`false` once the job was cancelled: stop working on it.'
        job:
          $ref: '#/components/schemas/JobView'
    JobKindView:
      type: string
      description: What a job asks of a worker.
      enum:
      - refine
      - qualify
    JobPage:
      type: object
      required:
      - items
      - total
      - limit
      - offset
      properties:
        items:
          type: array
          items:
            $ref: '#/components/schemas/JobView'
        limit:
          type: integer
          minimum: 0
        offset:
          type: integer
          minimum: 0
        total:
          type: integer
          minimum: 0
    JobRefView:
      type: object
      description: The refine job a `refine` decision queued (or reused).
      required:
      - id
      - status
      - href
      properties:
        href:
          type: string
          description: Where to follow it.
        id:
          type: integer
          format: int64
        result_skill:
          type:
          - string
          - 'null'
          description: The refined skill, once the job has succeeded.
        status:
          $ref: '#/components/schemas/JobStatusView'
    JobStatusView:
      type: string
      enum:
      - queued
      - running
      - succeeded
      - failed
      - cancelled
    JobView:
      type: object
      description: |-
        A worker job: fine-tune `base_skill` on the queried environment and task (`refine`), or
        evaluate the uploaded `base_skill` at its class (`qualify`).
      required:
      - id
      - kind
      - status
      - base_skill
      - family
      - environment
      - task
      - episodes
      - attempts
      - created_at
      - updated_at
      properties:
        attempts:
          type: integer
          format: int32
          description: Times a worker has claimed it.
          minimum: 0
        base_skill:
          type: string
        created_at:
          type: string
        environment:
          type: array
          items:
            type: number
            format: double
          description: Target environment features in schema order.
        episodes:
          type: integer
          description: Episode budget of the fine-tuning, or evaluation episodes of a qualification.
          minimum: 0
        error:
          type:
          - string
          - 'null'
        family:
          type: string
        id:
          type: integer
          format: int64
        kind:
          $ref: '#/components/schemas/JobKindView'
        lease_expires_at:
          type:
          - string
          - 'null'
        lease_owner:
          type:
          - string
          - 'null'
          description: The worker holding the lease.
        progress:
          type:
          - object
          - 'null'
        result_skill:
          type:
          - string
          - 'null'
          description: The skill the job added (refine) or qualified (qualify).
        status:
          $ref: '#/components/schemas/JobStatusView'
        task:
          type: array
          items:
            type: number
            format: double
          description: Target task features in the family's order.
        updated_at:
          type: string
    MemberView:
      type: object
      required:
      - skill
      - weight
      properties:
        skill:
          type: string
        weight:
          type: number
          format: double
          description: Action weight; the weights of a decision sum to 1.
    ModelVersionView:
      type: object
      required:
      - version
      - library_fingerprint
      - skills
      - active
      - created_at
      - summary
      properties:
        active:
          type: boolean
        created_at:
          type: string
        library_fingerprint:
          type: string
          description: Fingerprint of the library the model was trained on.
        run_id:
          type:
          - integer
          - 'null'
          format: int64
          description: The training run that produced it (`null` for an imported model).
        skills:
          type: integer
          minimum: 0
        summary:
          type: object
        version:
          type: string
          description: Content-derived id, e.g. `g1a2b3c4d5e6f`.
    Problem:
      type: object
      description: An error response (RFC 9457).
      required:
      - type
      - title
      - status
      - detail
      properties:
        detail:
          type: string
        field:
          type:
          - string
          - 'null'
          description: The offending request field (`task[2]`, `queries[3].family`, `weights`), when there is one.
        status:
          type: integer
          format: int32
          minimum: 0
        title:
          type: string
        type:
          type: string
          description: '`urn:skillgraph:problem:<slug>`, e.g. `urn:skillgraph:problem:invalid-input`.'
    QualificationRequest:
      type: object
      description: 'Body of `POST /v1/jobs/{id}/qualification`: a qualify job''s figures.'
      required:
      - lease_token
      - evaluation
      - first_seed
      - episodes
      properties:
        episodes:
          type: integer
          minimum: 1
        evaluation:
          type: object
        first_seed:
          type: integer
          format: int64
          description: Seed of the first evaluation episode (episode k uses `first_seed + k`).
          minimum: 0
        lease_token:
          type: string
      additionalProperties: false
    QueryRequest:
      type: object
      description: An environment + task query (docs/model.md#decision-rule).
      required:
      - environment
      - family
      - task
      properties:
        alpha_high:
          type:
          - number
          - 'null'
          format: double
          description: Select above this score (default 0.95); 0 < alpha_low ≤ alpha_high < 1.
        alpha_low:
          type:
          - number
          - 'null'
          format: double
          description: Refine at or below this score (default 0.85).
        environment:
          oneOf:
          - type: array
            items:
              type:
              - number
              - string
              description: A finite number, or a category label (e.g. `fixed`) or a number written as a string
          - type: object
            additionalProperties:
              type:
              - number
              - string
              description: A finite number, or a category label (e.g. `fixed`) or a number written as a string
          description: Features as a positional vector (paper order) or as an object by feature name
        family:
          type: string
          description: Task family, e.g. `flocking` or `adversarial`.
        max_blend:
          type:
          - integer
          - 'null'
          description: Most skills in a blend (default 2).
          minimum: 1
        span_guard:
          type:
          - boolean
          - 'null'
          description: Refine instead of blending outside the members' class span (default true).
        task:
          oneOf:
          - type: array
            items:
              type:
              - number
              - string
              description: A finite number, or a category label (e.g. `fixed`) or a number written as a string
          - type: object
            additionalProperties:
              type:
              - number
              - string
              description: A finite number, or a category label (e.g. `fixed`) or a number written as a string
          description: Features as a positional vector (paper order) or as an object by feature name
        top_k:
          type:
          - integer
          - 'null'
          description: Ranking rows to return (default 32).
          minimum: 1
      additionalProperties: false
      example:
        environment:
        - 1
        - 6
        family: flocking
        task:
        - 1
        - 0
        - 0.4
        - 3
    QueryResponse:
      type: object
      description: The answer to one query.
      required:
      - model_version
      - ranking
      - decision
      properties:
        decision:
          $ref: '#/components/schemas/DecisionView'
        expected:
          oneOf:
          - type: 'null'
          - $ref: '#/components/schemas/ExpectedView'
            description: |-
              What the acting skills are expected to do here (the outcome atlas); `null` when the atlas
              has no entry for them in this arena.
        job:
          oneOf:
          - type: 'null'
          - $ref: '#/components/schemas/JobRefView'
            description: |-
              For a `refine` decision: the fine-tuning job for this target (use `decision.skills`, the
              base skill, meanwhile) — queued now, still open, or succeeded already; `null` otherwise
              or when none was queued (`job_note` says why).
        job_note:
          type:
          - string
          - 'null'
          description: |-
            For a `refine` decision: why no job was queued (anonymous caller, quota, disabled), or
            what the succeeded job's skill is waiting for; `null` otherwise.
        model_version:
          type: string
          description: The graph model version that answered.
        ranking:
          type: array
          items:
            $ref: '#/components/schemas/RankedSkillView'
          description: Skills by score, best first.
    RankedSkillView:
      type: object
      required:
      - skill
      - score
      - env_score
      - task_score
      properties:
        env_score:
          type: number
          format: double
        score:
          type: number
          format: double
          description: S = S_e · S_t.
        skill:
          type: string
        task_score:
          type: number
          format: double
    Readiness:
      type: object
      required:
      - ready
      - model_version
      properties:
        model_version:
          type: string
          description: The version that answers queries.
        ready:
          type: boolean
    RetrainView:
      type: string
      enum:
      - 'off'
      - immediate
      - debounced
    RoleView:
      type: string
      enum:
      - query
      - operator
      - worker
    RunPage:
      type: object
      required:
      - items
      - total
      - limit
      - offset
      properties:
        items:
          type: array
          items:
            $ref: '#/components/schemas/RunView'
        limit:
          type: integer
          minimum: 0
        offset:
          type: integer
          minimum: 0
        total:
          type: integer
          minimum: 0
    RunStatusView:
      type: string
      enum:
      - running
      - succeeded
      - failed
    RunView:
      type: object
      required:
      - id
      - status
      - trigger
      - iteration
      - iterations
      - curve
      - library_fingerprint
      - skills
      - config
      - created_at
      properties:
        config:
          type: object
        created_at:
          type: string
        curve:
          type: array
          items:
            type: object
          description: 'Loss curve: one `{iteration, losses}` point per iteration.'
        error:
          type:
          - string
          - 'null'
        finished_at:
          type:
          - string
          - 'null'
        id:
          type: integer
          format: int64
        iteration:
          type: integer
          description: Iterations done so far (live while running).
          minimum: 0
        iterations:
          type: integer
          minimum: 0
        library_fingerprint:
          type: string
        losses:
          type:
          - object
          - 'null'
        model_version:
          type:
          - string
          - 'null'
        skills:
          type: integer
          minimum: 0
        status:
          $ref: '#/components/schemas/RunStatusView'
        trigger:
          type: string
          description: '`startup`, `manual` or `library_change`.'
    SchemaView:
      type: object
      required:
      - environment
      - families
      - family_margin_weight
      properties:
        environment:
          type: array
          items:
            $ref: '#/components/schemas/FeatureView'
        families:
          type: array
          items:
            $ref: '#/components/schemas/FamilyView'
        family_margin_weight:
          type: number
          format: double
          description: Margin weight of a family mismatch between two task samples.
    SkillPage:
      type: object
      required:
      - items
      - total
      - limit
      - offset
      properties:
        items:
          type: array
          items:
            $ref: '#/components/schemas/SkillView'
        limit:
          type: integer
          minimum: 0
        offset:
          type: integer
          minimum: 0
        total:
          type: integer
          description: Number of skills matching the filters.
          minimum: 0
    SkillStatusView:
      type: string
      enum:
      - active
      - retired
    SkillUploadForm:
      type: object
      description: |-
        The multipart body of `POST /v1/skills`.
        It documents the form; the handler reads the parts one by one.
      required:
      - metadata
      - weights
      properties:
        curve:
          type:
          - string
          - 'null'
          description: Training reward curve as CSV.
        metadata:
          type: string
          description: 'JSON: [`SkillMetadata`].'
          contentMediaType: application/json
        weights:
          type: string
          format: binary
          description: Safetensors file with `actor.fc<k>.weight/bias` (and optionally `critic.fc<k>.…`), F32.
          contentMediaType: application/octet-stream
    SkillView:
      type: object
      required:
      - name
      - environment
      - task
      - family
      - obs_dim
      - act_dim
      - status
      - admission
      - has_curve
      - created_at
      properties:
        act_dim:
          type: integer
          minimum: 0
        admission:
          $ref: '#/components/schemas/AdmissionView'
        created_at:
          type: string
        environment:
          type: string
        family:
          type: string
        has_curve:
          type: boolean
        metrics:
          type:
          - object
          - 'null'
        name:
          type: string
        obs_dim:
          type: integer
          minimum: 0
        provenance:
          type:
          - string
          - 'null'
        retired_at:
          type:
          - string
          - 'null'
        status:
          $ref: '#/components/schemas/SkillStatusView'
        task:
          type: string
        weights:
          oneOf:
          - type: 'null'
          - $ref: '#/components/schemas/WeightsView'
            description: '`null` for skills listed without a trained policy.'
    TaskClassView:
      type: object
      required:
      - name
      - family
      - features
      properties:
        family:
          type: string
        features:
          type: object
          description: Feature name → number, `[lo, hi]` range or category label
          additionalProperties:
            oneOf:
            - type: number
            - type: array
              items:
                type: number
              maxItems: 2
              minItems: 2
            - type: string
        name:
          type: string
    TokenList:
      type: object
      required:
      - items
      properties:
        items:
          type: array
          items:
            $ref: '#/components/schemas/TokenView'
    TokenView:
      type: object
      description: A stored token.
      required:
      - id
      - name
      - role
      - created_at
      properties:
        created_at:
          type: string
        id:
          type: integer
          format: int64
        name:
          type: string
        revoked_at:
          type:
          - string
          - 'null'
          description: When it was revoked; `null` while it is valid.
        role:
          $ref: '#/components/schemas/RoleView'
    TrainAccepted:
      type: object
      description: Answer to `POST /v1/graph/train`.
      required:
      - run_id
      - run
      properties:
        run:
          type: string
          description: Where to follow the run.
        run_id:
          type: integer
          format: int64
    TrainRequest:
      type: object
      description: Body of `POST /v1/graph/train`.
      properties:
        cold:
          type: boolean
          description: |-
            Train from scratch; by default the run starts warm from the active model when the schema
            and the encoder shape are unchanged.
        config:
          type:
          - object
          - 'null'
      additionalProperties: false
      example:
        config:
          iterations: 200
          seed: 7
    TrainingView:
      type: object
      description: The run in progress.
      required:
      - run_id
      - trigger
      - iteration
      - iterations
      properties:
        iteration:
          type: integer
          minimum: 0
        iterations:
          type: integer
          minimum: 0
        run_id:
          type: integer
          format: int64
        trigger:
          type: string
    VersionPage:
      type: object
      required:
      - items
      - total
      - limit
      - offset
      properties:
        items:
          type: array
          items:
            $ref: '#/components/schemas/ModelVersionView'
        limit:
          type: integer
          minimum: 0
        offset:
          type: integer
          minimum: 0
        total:
          type: integer
          minimum: 0
    WeightsView:
      type: object
      required:
      - sha256
      - size
      properties:
        sha256:
          type: string
          description: SHA-256 of the safetensors bytes (also the download's ETag).
        size:
          type: integer
          minimum: 0
  responses:
    Problem:
      description: An error, as RFC 9457 problem details
      content:
        application/problem+json:
          schema:
            $ref: '#/components/schemas/Problem'
  securitySchemes:
    bearer:
      type: http
      scheme: bearer
tags:
- name: query
  description: Environment + task → ranking and decision
- name: skills
  description: The skill library
- name: schema
  description: Feature schema and classes
- name: graph
  description: 'Graph model: training runs, versions, activation'
- name: jobs
  description: Refine jobs and the worker protocol
- name: tokens
  description: 'API tokens: list and revoke'
- name: operations
  description: Probes, metrics and this document
