openapi: 3.1.0
info:
  title: dmp-planner
  version: 0.1.0
  description: |
    Learns Dynamic Movement Primitives (DMPs) from demonstrations of activities of daily living
    recorded on a KUKA LWR 4+ and serves plans to the robot bridge. Each patient's parameters
    live in that patient's own SQLite database; each clinic has its own catalog of keys,
    patients and an append-only audit log.

    Roles: an operator (`admin`) key manages clinics and their keys; a `clinician` key manages
    patients, demonstrations and plans; a `bridge` key only plans and reports executions.
    Send keys as `Authorization: Bearer <key>`. Another clinic's patient is a 404.

    Every error is `application/problem+json` with a stable `code`. A request wrong in
    several ways is answered about the first fault in this order: its key (401, or 403 for a
    role the route does not allow), its path (404 for an id that is not a UUID or names nothing
    in the caller's clinic, 400 for a malformed name), then its query and body. Every audit row carries
    its link in its log's hash chain (`hash`; `dmp-planner audit verify` checks them all).

    Cost limits: what one request of a role may ask to compute (defaults; operators change
    them with `--cost-limit role.limit=N`). `plan_samples`, a plan's samples (`duration / dt`):
    clinician 200,000, bridge 60,000. `ik_plan_samples`, a plan whose every sample is solved
    by inverse kinematics (every cartesian plan, slowed or not, the generalisation check's
    plans, the fan figure): clinician 20,000, bridge 6,000. Beyond either, 422
    `plan_too_large`.
    `learn_samples`, the samples a learn fits over all subtasks: 20,000 for both; trials with
    more are averaged onto that many (each subtask its share, `samples` in the summary), and an
    explicit `samples` asking more is 422 `over_cost_limit`.
servers:
  - url: http://127.0.0.1:8080
security:
  - bearer: []
tags:
  - name: ops
  - name: operators
  - name: patients
  - name: tasks
  - name: plans
  - name: robots
  - name: activities
  - name: plots
  - name: ui
paths:
  /:
    get:
      tags: [ui]
      summary: The clinician's web page
      description: |
        Sign in with a clinic key (kept in the tab's sessionStorage and sent as the bearer token),
        list patients and tasks, upload a CSV recording with learning progress, read the learned
        summary and the figures, request a plan. Plain HTML and a small script, no external
        resources.
      operationId: page
      security: []
      responses:
        "200":
          description: The page.
          content:
            text/html:
              schema: { type: string }
  /ui/app.js:
    get:
      tags: [ui]
      summary: The page's script
      operationId: pageScript
      security: []
      responses:
        "200":
          description: The script.
          content:
            text/javascript:
              schema: { type: string }
  /ui/app.css:
    get:
      tags: [ui]
      summary: The page's style sheet
      operationId: pageStyle
      security: []
      responses:
        "200":
          description: The style sheet.
          content:
            text/css:
              schema: { type: string }
  /healthz:
    get:
      tags: [ops]
      summary: Liveness
      operationId: healthz
      security: []
      responses:
        "200":
          description: The process is up.
          content:
            application/json:
              schema: { $ref: "#/components/schemas/Status" }
        default: { $ref: "#/components/responses/Problem" }
  /readyz:
    get:
      tags: [ops]
      summary: Readiness (storage answers)
      operationId: readyz
      security: []
      responses:
        "200":
          description: Ready for traffic.
          content:
            application/json:
              schema: { $ref: "#/components/schemas/Status" }
        default: { $ref: "#/components/responses/Problem" }
  /metrics:
    get:
      tags: [ops]
      summary: Prometheus metrics
      description: Request counts and latencies by route (`http_requests_total`, `http_request_duration_seconds`), learn and plan durations (`dmp_learn_duration_seconds`, `dmp_plan_duration_seconds`).
      operationId: metrics
      security: []
      responses:
        "200":
          description: Prometheus text exposition format.
          content:
            text/plain:
              schema: { type: string }
        default: { $ref: "#/components/responses/Problem" }
  /openapi.yaml:
    get:
      tags: [ops]
      summary: This contract
      operationId: openapi
      security: []
      responses:
        "200":
          description: The OpenAPI document.
          content:
            application/yaml:
              schema: { type: string }
        default: { $ref: "#/components/responses/Problem" }

  /v1/clinics:
    post:
      tags: [operators]
      summary: Create a clinic
      description: "Role: admin."
      operationId: createClinic
      requestBody:
        required: true
        content:
          application/json:
            schema: { $ref: "#/components/schemas/NewClinic" }
      responses:
        "201":
          description: Created.
          content:
            application/json:
              schema: { $ref: "#/components/schemas/Clinic" }
        default: { $ref: "#/components/responses/Problem" }
    get:
      tags: [operators]
      summary: List clinics
      description: "Role: admin."
      operationId: listClinics
      responses:
        "200":
          description: Every clinic of the deployment.
          content:
            application/json:
              schema:
                type: object
                required: [clinics]
                properties:
                  clinics:
                    type: array
                    items: { $ref: "#/components/schemas/Clinic" }
        default: { $ref: "#/components/responses/Problem" }
  /v1/clinics/{clinic_id}/keys:
    parameters:
      - $ref: "#/components/parameters/ClinicId"
    post:
      tags: [operators]
      summary: Create a key for a clinic
      description: "Role: admin. The key is in this response only; only its hash is stored."
      operationId: createKey
      requestBody:
        required: true
        content:
          application/json:
            schema: { $ref: "#/components/schemas/NewKey" }
      responses:
        "201":
          description: Created.
          content:
            application/json:
              schema: { $ref: "#/components/schemas/CreatedKey" }
        default: { $ref: "#/components/responses/Problem" }
    get:
      tags: [operators]
      summary: List a clinic's keys (never their secrets)
      description: "Role: admin."
      operationId: listKeys
      responses:
        "200":
          description: The clinic's keys.
          content:
            application/json:
              schema:
                type: object
                required: [keys]
                properties:
                  keys:
                    type: array
                    items: { $ref: "#/components/schemas/KeyRecord" }
        default: { $ref: "#/components/responses/Problem" }
  /v1/clinics/{clinic_id}/keys/{key_id}:
    parameters:
      - $ref: "#/components/parameters/ClinicId"
      - name: key_id
        in: path
        required: true
        schema: { type: string, maxLength: 64 }
    delete:
      tags: [operators]
      summary: Revoke a key
      description: "Role: admin."
      operationId: revokeKey
      responses:
        "204":
          description: Revoked.
        default: { $ref: "#/components/responses/Problem" }
  /v1/clinics/{clinic_id}/audit:
    parameters:
      - $ref: "#/components/parameters/ClinicId"
    get:
      tags: [operators]
      summary: A clinic's audit log
      description: "Role: admin."
      operationId: clinicAudit
      parameters:
        - $ref: "#/components/parameters/After"
        - $ref: "#/components/parameters/Limit"
      responses:
        "200":
          description: Entries in order.
          content:
            application/json:
              schema: { $ref: "#/components/schemas/AuditPage" }
        default: { $ref: "#/components/responses/Problem" }
  /v1/activities:
    get:
      tags: [activities]
      summary: The built-in activities and the clinic's own
      description: "Role: clinician. Drinking (4 subtasks), eating (5) and pouring (4), then the clinic's definitions by name."
      operationId: listActivities
      responses:
        "200":
          description: Activities.
          content:
            application/json:
              schema:
                type: object
                required: [activities]
                properties:
                  activities:
                    type: array
                    items: { $ref: "#/components/schemas/Activity" }
        default: { $ref: "#/components/responses/Problem" }
  /v1/activities/{activity}:
    parameters:
      - $ref: "#/components/parameters/ActivityName"
    get:
      tags: [activities]
      summary: One activity
      description: "Role: clinician. A built-in one, or one of the clinic's; another clinic's is a 404 unknown_activity."
      operationId: getActivity
      responses:
        "200":
          description: The activity.
          content:
            application/json:
              schema: { $ref: "#/components/schemas/Activity" }
        default: { $ref: "#/components/responses/Problem" }
    put:
      tags: [activities]
      summary: Define or redefine one of the clinic's activities
      description: |
        Role: clinician. An ordered list of 1-20 subtasks, each ending at a fixed place
        (`{"kind":"fixed","place":"mouth"}`) or at a named object (`{"kind":"object","object":"sponge"}`),
        whose goal then moves with the object. Built-in names are a 409 conflict. Demonstrations
        learned before keep the definition they were learned with.
      operationId: putActivity
      requestBody:
        required: true
        content:
          application/json:
            schema: { $ref: "#/components/schemas/ActivityDefinition" }
      responses:
        "200":
          description: Redefined.
          content:
            application/json:
              schema: { $ref: "#/components/schemas/Activity" }
        "201":
          description: Defined.
          content:
            application/json:
              schema: { $ref: "#/components/schemas/Activity" }
        default: { $ref: "#/components/responses/Problem" }
  /v1/audit:
    get:
      tags: [patients]
      summary: Your clinic's audit log
      description: "Role: clinician."
      operationId: audit
      parameters:
        - $ref: "#/components/parameters/After"
        - $ref: "#/components/parameters/Limit"
      responses:
        "200":
          description: Entries in order.
          content:
            application/json:
              schema: { $ref: "#/components/schemas/AuditPage" }
        default: { $ref: "#/components/responses/Problem" }

  /v1/patients:
    post:
      tags: [patients]
      summary: Create a patient (and their database)
      description: "Role: clinician. The body may be empty."
      operationId: createPatient
      requestBody:
        required: false
        content:
          application/json:
            schema: { $ref: "#/components/schemas/NewPatient" }
      responses:
        "201":
          description: Created.
          content:
            application/json:
              schema: { $ref: "#/components/schemas/Patient" }
        default: { $ref: "#/components/responses/Problem" }
    get:
      tags: [patients]
      summary: List your clinic's patients
      description: "Role: clinician."
      operationId: listPatients
      responses:
        "200":
          description: Patients.
          content:
            application/json:
              schema:
                type: object
                required: [patients]
                properties:
                  patients:
                    type: array
                    items: { $ref: "#/components/schemas/Patient" }
        default: { $ref: "#/components/responses/Problem" }
  /v1/patients/{patient_id}:
    parameters:
      - $ref: "#/components/parameters/PatientId"
    get:
      tags: [patients]
      summary: A patient, their tasks and database size
      description: "Role: clinician."
      operationId: showPatient
      responses:
        "200":
          description: The patient.
          content:
            application/json:
              schema: { $ref: "#/components/schemas/PatientDetail" }
        default: { $ref: "#/components/responses/Problem" }
    delete:
      tags: [patients]
      summary: Erase a patient (deletes their database file)
      description: "Role: clinician."
      operationId: erasePatient
      responses:
        "204":
          description: Erased.
        default: { $ref: "#/components/responses/Problem" }
  /v1/patients/{patient_id}/export:
    parameters:
      - $ref: "#/components/parameters/PatientId"
    get:
      tags: [patients]
      summary: Download the patient's SQLite database
      description: "Role: clinician. A consistent snapshot (VACUUM INTO) of the file."
      operationId: exportPatient
      responses:
        "200":
          description: The database file.
          content:
            application/vnd.sqlite3:
              schema: { type: string, format: binary }
        default: { $ref: "#/components/responses/Problem" }
  /v1/patients/{patient_id}/tasks:
    parameters:
      - $ref: "#/components/parameters/PatientId"
    get:
      tags: [tasks]
      summary: The patient's learned tasks
      description: "Role: clinician."
      operationId: listTasks
      responses:
        "200":
          description: Tasks.
          content:
            application/json:
              schema:
                type: object
                required: [tasks]
                properties:
                  tasks:
                    type: array
                    items: { $ref: "#/components/schemas/TaskListing" }
        default: { $ref: "#/components/responses/Problem" }
  /v1/patients/{patient_id}/tasks/{task}:
    parameters:
      - $ref: "#/components/parameters/PatientId"
      - $ref: "#/components/parameters/Task"
    get:
      tags: [tasks]
      summary: What was learned for a task
      description: "Role: clinician. Per subtask and dimension: kernels, NDE, MSI, bytes."
      operationId: taskSummary
      responses:
        "200":
          description: The learned summary.
          content:
            application/json:
              schema: { $ref: "#/components/schemas/TaskSummary" }
        default: { $ref: "#/components/responses/Problem" }
  /v1/patients/{patient_id}/tasks/{task}/demonstrations:
    parameters:
      - $ref: "#/components/parameters/PatientId"
      - $ref: "#/components/parameters/Task"
    post:
      tags: [tasks]
      summary: Upload a demonstration and learn it
      description: |
        Role: clinician. One or more trials of the task, each a 7-joint trajectory (rad) with
        time stamps (s) at 100-1000 Hz, optionally the flange pose and object positions. The
        trials are low-pass filtered, cut into subtasks, lined up where each trial's movement
        begins and ends, averaged, and learned in joint and Cartesian space. Raw trials are kept
        for relearning.

        Subtasks: `boundaries` are seconds from each trial's first sample, one list for every
        trial or one list per trial (trials rarely keep the same timing); without them, each
        trial is cut on its own at its longest rests, into as many subtasks as the activity has
        (with `objects`) or as trial 0 has movements (a plain task), keeping every slow end.
        An activity's targets (end joints, flange pose, hand-object offset, speed profile) are
        then the mean of where each trial really ended each subtask. The summary's
        `options.segments` says where each trial was cut. Inconsistent boundaries (a list per
        trial for some trials only, lists of different lengths, out of order, outside their
        trial, a subtask under 10 samples), or a trial that cannot be cut automatically, are
        refused with `invalid_boundaries` and nothing is stored.

        With `Prefer: respond-async` the answer is 202 with a learn job (`Location` names it):
        poll `GET .../learn-jobs/{job_id}` for progress, then the same summary or problem.

        As CSV (`text/csv`): header `t,j1,j2,j3,j4,j5,j6,j7`, optionally a leading `trial`
        column for several trials and the pose columns `x,y,z,qw,qx,qy,qz`; learning options
        and `boundaries` as query parameters (one list per trial separated by `;`, in the order
        the trials first appear). As raw little-endian f32 (`application/octet-stream`): one trial,
        rows of 7 joints, the time step in the header `x-time-step` (s) and optionally the
        column names in `x-columns`; learning options as query parameters.
      operationId: uploadDemonstration
      parameters:
        - { name: prefer, in: header, description: "respond-async: answer 202 at once with a learn job to poll for progress (RFC 7240).", schema: { type: string, enum: [respond-async] } }
        - { name: x-time-step, in: header, description: "Raw f32 only: seconds between samples.", schema: { type: string } }
        - { name: x-columns, in: header, description: "Raw f32 only: the 7 column names, comma-separated.", schema: { type: string } }
        - { name: boundaries, in: query, description: "CSV and raw f32 only: subtask boundaries, seconds from each trial's first sample, comma-separated; one such list per trial separated by ';' (in the order the trials first appear), or one list for every trial; leave it out to segment automatically.", schema: { type: string, pattern: "^-?[0-9]+(\\.[0-9]+)?([eE][-+]?[0-9]+)?(,-?[0-9]+(\\.[0-9]+)?([eE][-+]?[0-9]+)?)*(;-?[0-9]+(\\.[0-9]+)?([eE][-+]?[0-9]+)?(,-?[0-9]+(\\.[0-9]+)?([eE][-+]?[0-9]+)?)*)*$", examples: ["1.8,3.2,4.9", "1.8,3.2,4.9;1.9,3.4,5.1"] } }
        - { name: layout, in: query, description: "CSV and raw f32 only (default equal).", schema: { type: string, enum: [equal, optimized, equal-phase] } }
        - { name: regression, in: query, description: "CSV and raw f32 only.", schema: { type: string, enum: [lwr, ls] } }
        - { name: kernels, in: query, description: "CSV and raw f32 only: a fixed kernel count.", schema: { type: integer, minimum: 2, maximum: 500 } }
        - { name: max_nde, in: query, description: "CSV and raw f32 only.", schema: { type: number, exclusiveMinimum: 0, maximum: 1 } }
        - { name: max_kernels, in: query, description: "CSV and raw f32 only.", schema: { type: integer, minimum: 2, maximum: 500 } }
        - { name: cutoff_hz, in: query, description: "CSV and raw f32 only; 0 disables the filter.", schema: { type: number, minimum: 0 } }
        - { name: spaces, in: query, description: "CSV and raw f32 only: joint, cartesian or both, comma-separated, each once.", schema: { type: string, pattern: "^(joint|cartesian)(,(joint|cartesian))?$" } }
        - { name: samples, in: query, description: "CSV and raw f32 only.", schema: { type: integer, minimum: 10, maximum: 10000 } }
        - { name: keep_poor_fit, in: query, description: "CSV and raw f32 only: store a learn that misses max_nde (otherwise 422 fit_above_threshold).", schema: { type: boolean } }
      requestBody:
        required: true
        content:
          application/json:
            schema: { $ref: "#/components/schemas/Upload" }
          text/csv:
            schema: { type: string }
          application/octet-stream:
            schema: { type: string, format: binary }
      responses:
        "201":
          description: Learned and stored.
          headers:
            Location:
              schema: { type: string }
          content:
            application/json:
              schema: { $ref: "#/components/schemas/TaskSummary" }
        "202":
          description: "Accepted with Prefer: respond-async: learning in the background."
          headers:
            Location:
              schema: { type: string }
          content:
            application/json:
              schema: { $ref: "#/components/schemas/LearnJob" }
        default: { $ref: "#/components/responses/Problem" }
  /v1/patients/{patient_id}/tasks/{task}/learn-jobs/{job_id}:
    parameters:
      - $ref: "#/components/parameters/PatientId"
      - $ref: "#/components/parameters/Task"
      - $ref: "#/components/parameters/JobId"
    get:
      tags: [tasks]
      summary: Progress of a background learn
      description: |
        Role: clinician. `done` of `total` units (one per joint and per Cartesian space of each
        subtask); `state` running, then succeeded (with the summary) or failed (with the problem
        the upload would have answered). Kept 10 minutes after it finishes.
      operationId: learnJob
      responses:
        "200":
          description: The job.
          content:
            application/json:
              schema: { $ref: "#/components/schemas/LearnJob" }
        default: { $ref: "#/components/responses/Problem" }
  /v1/patients/{patient_id}/tasks/{task}/plots/reproduction.svg:
    parameters:
      - $ref: "#/components/parameters/PatientId"
      - $ref: "#/components/parameters/Task"
    get:
      tags: [plots]
      summary: Demonstration against learned primitive, per dimension
      description: |
        Role: clinician. The demonstration as it was learned (filtered, segmented, trials
        averaged) and the learned primitive rolled out with its start, goal and duration, one
        panel per joint (deg) or per Cartesian coordinate (mm, quaternion), the error between
        them shaded, subtask boundaries dashed.
      operationId: plotReproduction
      parameters:
        - $ref: "#/components/parameters/PlotSpace"
      responses:
        "200": { $ref: "#/components/responses/Svg" }
        default: { $ref: "#/components/responses/Problem" }
  /v1/patients/{patient_id}/tasks/{task}/plots/error.svg:
    parameters:
      - $ref: "#/components/parameters/PatientId"
      - $ref: "#/components/parameters/Task"
    get:
      tags: [plots]
      summary: Reproduction error over normalised time
      description: |
        Role: clinician. Per dimension, |demonstration - learned| in percent of the NDE
        normaliser, over the task's normalised time; the search threshold when errors come
        near it.
      operationId: plotError
      parameters:
        - $ref: "#/components/parameters/PlotSpace"
      responses:
        "200": { $ref: "#/components/responses/Svg" }
        default: { $ref: "#/components/responses/Problem" }
  /v1/patients/{patient_id}/tasks/{task}/plots/kernels.svg:
    parameters:
      - $ref: "#/components/parameters/PatientId"
      - $ref: "#/components/parameters/Task"
    get:
      tags: [plots]
      summary: Kernel centres and widths with the critical points
      description: |
        Role: clinician. Every Gaussian of one dimension's forcing term over normalised time,
        centres marked, critical points dashed; the layout in use beside the other one
        (equal or optimized) with the same kernel count.
      operationId: plotKernels
      parameters:
        - $ref: "#/components/parameters/PlotSpace"
        - { name: subtask, in: query, description: "Subtask index from 0 (default 0).", schema: { type: integer, minimum: 0 } }
        - { name: dimension, in: query, description: "j1..j7, or x, y, z in cartesian space (default the first).", schema: { type: string } }
      responses:
        "200": { $ref: "#/components/responses/Svg" }
        default: { $ref: "#/components/responses/Problem" }
  /v1/patients/{patient_id}/tasks/{task}/plots/plan.svg:
    parameters:
      - $ref: "#/components/parameters/PatientId"
      - $ref: "#/components/parameters/Task"
    get:
      tags: [plots]
      summary: A plan against the recorded movement
      description: "Role: clinician. The query of GET .../plan (objects included: the demonstration recorded nearest plans); one panel per joint (deg) or position coordinate (mm)."
      operationId: plotPlan
      parameters:
        - { name: space, in: query, description: "Default: cartesian for a task learned with objects (an activity; judged and streamed through its joint setpoints), joint otherwise.", schema: { type: string, enum: [joint, cartesian] } }
        - { name: objects, in: query, description: "Where the activity's objects stand now, name:x,y,z (m), several separated by ';'; the demonstration recorded nearest is used.", schema: { type: string, pattern: "^[^:;\\s]([^:;]*[^:;\\s])?:-?[0-9]+(\\.[0-9]+)?([eE][-+]?[0-9]+)?,-?[0-9]+(\\.[0-9]+)?([eE][-+]?[0-9]+)?,-?[0-9]+(\\.[0-9]+)?([eE][-+]?[0-9]+)?(;[^:;\\s]([^:;]*[^:;\\s])?:-?[0-9]+(\\.[0-9]+)?([eE][-+]?[0-9]+)?,-?[0-9]+(\\.[0-9]+)?([eE][-+]?[0-9]+)?,-?[0-9]+(\\.[0-9]+)?([eE][-+]?[0-9]+)?)*$" } }
        - { name: joint_setpoints, in: query, description: "Cartesian plans only: draw the joint setpoints (inverse kinematics of every sample; computed and checked against every limit either way).", schema: { type: boolean } }
        - { name: on_too_fast, in: query, description: "What a plan too fast for the robot's velocity or acceleration limits at the asked pace becomes: slow (the default: each subtask that is too fast slowed, its speed profile's shape kept, to the fastest timing within the limits; the plan's time_scale says by how much) or refuse (422 plan_too_fast with a feasible_duration_s).", schema: { type: string, enum: [slow, refuse] } }
        - { name: start, in: query, description: "Comma-separated: 7 joints (rad), or x,y,z,qw,qx,qy,qz for cartesian.", schema: { type: string, pattern: "^-?[0-9]+(\\.[0-9]+)?([eE][-+]?[0-9]+)?(,-?[0-9]+(\\.[0-9]+)?([eE][-+]?[0-9]+)?){6}$" } }
        - { name: start_joints, in: query, description: "Instead of start: the robot's current joints (rad).", schema: { type: string, pattern: "^-?[0-9]+(\\.[0-9]+)?([eE][-+]?[0-9]+)?(,-?[0-9]+(\\.[0-9]+)?([eE][-+]?[0-9]+)?){6}$" } }
        - { name: goal, in: query, description: "Comma-separated, like start.", schema: { type: string, pattern: "^-?[0-9]+(\\.[0-9]+)?([eE][-+]?[0-9]+)?(,-?[0-9]+(\\.[0-9]+)?([eE][-+]?[0-9]+)?){6}$" } }
        - { name: duration, in: query, description: "Total seconds.", schema: { type: number, exclusiveMinimum: 0 } }
        - { name: dt, in: query, description: "Time step, seconds.", schema: { type: number, exclusiveMinimum: 0 } }
      responses:
        "200": { $ref: "#/components/responses/Svg" }
        default: { $ref: "#/components/responses/Problem" }
  /v1/patients/{patient_id}/tasks/{task}/plots/fan.svg:
    parameters:
      - $ref: "#/components/parameters/PatientId"
      - $ref: "#/components/parameters/Task"
    get:
      tags: [plots]
      summary: Plans for a grid of object positions (generalisation)
      description: |
        Role: clinician. The hand's path as recorded and as planned for every position of a
        size x size grid on the table plane, from above and from the front (paper Fig. 7, 8).
        An activity (uploaded with object positions) moves its objects, as the generalisation
        check does, and marks the hand targets that moved with them; another task moves its
        final position (Cartesian plans). Refused positions are left out and counted.
      operationId: plotFan
      parameters:
        - { name: size, in: query, description: "Positions per side, odd (default 5; the recorded centre is left out).", schema: { type: integer, minimum: 3, maximum: 11 } }
        - { name: spacing, in: query, description: "Metres between neighbouring positions (default 0.1 for an activity, 0.05 otherwise).", schema: { type: number, exclusiveMinimum: 0, maximum: 0.5 } }
        - { name: space, in: query, description: "An activity's planning space (default cartesian, every sample checked by inverse kinematics).", schema: { type: string, enum: [joint, cartesian] } }
      responses:
        "200": { $ref: "#/components/responses/Svg" }
        default: { $ref: "#/components/responses/Problem" }
  /v1/patients/{patient_id}/tasks/{task}/relearn:
    parameters:
      - $ref: "#/components/parameters/PatientId"
      - $ref: "#/components/parameters/Task"
    post:
      tags: [tasks]
      summary: Learn the newest demonstration again with other settings
      description: "Role: clinician. The body may be empty (default settings)."
      operationId: relearn
      requestBody:
        required: false
        content:
          application/json:
            schema: { $ref: "#/components/schemas/Relearn" }
      responses:
        "201":
          description: Learned and stored as the task's current primitive.
          content:
            application/json:
              schema: { $ref: "#/components/schemas/TaskSummary" }
        default: { $ref: "#/components/responses/Problem" }
  /v1/patients/{patient_id}/tasks/{task}/plan:
    parameters:
      - $ref: "#/components/parameters/PatientId"
      - $ref: "#/components/parameters/Task"
    get:
      tags: [plans]
      summary: Plan a task (vectors as query parameters)
      description: |
        Role: clinician or bridge. From `start` (the robot's current state) or the recorded one, to
        `goal` or the recorded one; subtasks chained so each starts where the previous ended.
        `Accept: application/json` (default), `text/csv`, or `application/octet-stream`
        (little-endian f32 rows). Every format states the time step and columns in the headers
        `x-time-step` and `x-columns`.
      operationId: planGet
      parameters:
        - { name: space, in: query, description: "Default: cartesian for a task learned with objects (an activity; judged and streamed through its joint setpoints), joint otherwise.", schema: { type: string, enum: [joint, cartesian] } }
        - { name: start, in: query, description: "Comma-separated: 7 joints (rad), or x,y,z,qw,qx,qy,qz for cartesian.", schema: { type: string, pattern: "^-?[0-9]+(\\.[0-9]+)?([eE][-+]?[0-9]+)?(,-?[0-9]+(\\.[0-9]+)?([eE][-+]?[0-9]+)?){6}$" } }
        - { name: start_joints, in: query, description: "Instead of start: the robot's current joints (rad), comma-separated; a cartesian plan starts at their flange pose.", schema: { type: string, pattern: "^-?[0-9]+(\\.[0-9]+)?([eE][-+]?[0-9]+)?(,-?[0-9]+(\\.[0-9]+)?([eE][-+]?[0-9]+)?){6}$" } }
        - { name: goal, in: query, description: "Comma-separated, like start.", schema: { type: string, pattern: "^-?[0-9]+(\\.[0-9]+)?([eE][-+]?[0-9]+)?(,-?[0-9]+(\\.[0-9]+)?([eE][-+]?[0-9]+)?){6}$" } }
        - { name: objects, in: query, description: "Where the activity's objects stand now, name:x,y,z (m, base frame), several separated by ';', e.g. glass:0.6,0.1,-0.24. Goals attached to an object move with it; the demonstration recorded nearest is used.", schema: { type: string, pattern: "^[^:;\\s]([^:;]*[^:;\\s])?:-?[0-9]+(\\.[0-9]+)?([eE][-+]?[0-9]+)?,-?[0-9]+(\\.[0-9]+)?([eE][-+]?[0-9]+)?,-?[0-9]+(\\.[0-9]+)?([eE][-+]?[0-9]+)?(;[^:;\\s]([^:;]*[^:;\\s])?:-?[0-9]+(\\.[0-9]+)?([eE][-+]?[0-9]+)?,-?[0-9]+(\\.[0-9]+)?([eE][-+]?[0-9]+)?,-?[0-9]+(\\.[0-9]+)?([eE][-+]?[0-9]+)?)*$" } }
        - { name: joint_setpoints, in: query, description: "Cartesian plans only: give the joint setpoints (inverse kinematics of every sample) in the response; default true. They are computed and checked against every joint limit either way.", schema: { type: boolean } }
        - { name: on_too_fast, in: query, description: "What a plan too fast for the robot's velocity or acceleration limits at the asked pace becomes: slow (the default: each subtask that is too fast slowed, its speed profile's shape kept, to the fastest timing within the limits; the plan's time_scale says by how much) or refuse (422 plan_too_fast with a feasible_duration_s).", schema: { type: string, enum: [slow, refuse] } }
        - { name: duration, in: query, description: "Total seconds.", schema: { type: number, exclusiveMinimum: 0 } }
        - { name: dt, in: query, description: "Time step, seconds.", schema: { type: number, exclusiveMinimum: 0 } }
        - { name: generalisation, in: query, description: "How moved goals are reached: similarity (the demonstrated path moved, turned about the vertical, tilted and scaled as a whole so its start and goal land on the new ones, which keeps its speed profile; the default), offset (the demonstrated movement plus the start and goal offsets blended by a minimum-jerk ramp) or paper (eq. 2, the forcing term scaled by g - y0).", schema: { type: string, enum: [paper, offset, similarity] } }
      responses:
        "200": { $ref: "#/components/responses/Plan" }
        default: { $ref: "#/components/responses/Problem" }
    post:
      tags: [plans]
      summary: Plan a task (JSON request, goals per subtask)
      description: "Role: clinician or bridge. Formats as for GET."
      operationId: planPost
      requestBody:
        required: true
        content:
          application/json:
            schema: { $ref: "#/components/schemas/PlanRequest" }
      responses:
        "200": { $ref: "#/components/responses/Plan" }
        default: { $ref: "#/components/responses/Problem" }
  /v1/patients/{patient_id}/tasks/{task}/generalisation:
    parameters:
      - $ref: "#/components/parameters/PatientId"
      - $ref: "#/components/parameters/Task"
    post:
      tags: [plans]
      summary: Generalisation check over a grid of object positions
      description: |
        Role: clinician. Plans the task's current model (learned with object positions) for the
        objects displaced over a grid around where they were recorded (default 5 x 5, 0.1 m
        apart: 24 positions) and reports the success rate. A position succeeds when the plan is
        not refused (no joint position or velocity limit crossed, everything reachable), the
        hand ends every subtask within 1 cm and 5 degrees of its moved target, and every
        subtask's hand speed profile correlates with the demonstration's by at least 0.9
        (Pearson). The body may be empty.
      operationId: generalisation
      requestBody:
        required: false
        content:
          application/json:
            schema: { $ref: "#/components/schemas/CheckSpec" }
      responses:
        "200":
          description: The check.
          content:
            application/json:
              schema: { $ref: "#/components/schemas/CheckReport" }
        default: { $ref: "#/components/responses/Problem" }
  /v1/patients/{patient_id}/tasks/{task}/executions:
    parameters:
      - $ref: "#/components/parameters/PatientId"
      - $ref: "#/components/parameters/Task"
    post:
      tags: [plans]
      summary: Start the task's plan on a robot, or report how an execution went
      description: |
        Role: clinician or bridge. With `robot` (StartExecution), the plan is checked by
        planning it once, then queued for that robot: 201 with a RobotExecution in state
        `queued`; the robot's bridge picks it up on its next poll, plans from the arm's
        measured pose and streams it in command mode. With `"mode": "live"` the bridge
        instead receives the learned activity (`GET /v1/robots/{robot}/executions/{id}/live`)
        and integrates it at the robot's cycle: objects may be moved while it runs (`POST
        .../executions/{id}/objects`, or the object-update datagram signed with the
        `update_key` of the 201, which only this answer carries), and the patient slows or
        holds it (the task's `coupling` learning settings). A live execution takes no `goal`,
        `goals` or `duration` (422 live_unavailable), and needs an activity learned in
        Cartesian space (422 live_unavailable). Without `robot` (NewExecution), a finished
        execution's outcome is recorded (201, Execution).
      operationId: recordExecution
      requestBody:
        required: true
        content:
          application/json:
            schema:
              oneOf:
                - $ref: "#/components/schemas/StartExecution"
                - $ref: "#/components/schemas/NewExecution"
      responses:
        "201":
          description: Queued (RobotExecution) or recorded (Execution).
          content:
            application/json:
              schema:
                oneOf:
                  - $ref: "#/components/schemas/RobotExecution"
                  - $ref: "#/components/schemas/Execution"
        default: { $ref: "#/components/responses/Problem" }
    get:
      tags: [plans]
      summary: Executions of the task
      description: "Role: clinician or bridge."
      operationId: listExecutions
      responses:
        "200":
          description: Executions in order.
          content:
            application/json:
              schema:
                type: object
                required: [executions]
                properties:
                  executions:
                    type: array
                    items: { $ref: "#/components/schemas/Execution" }
        default: { $ref: "#/components/responses/Problem" }
  /v1/patients/{patient_id}/tasks/{task}/executions/{execution_id}:
    parameters:
      - $ref: "#/components/parameters/PatientId"
      - $ref: "#/components/parameters/Task"
      - $ref: "#/components/parameters/ExecutionId"
    get:
      tags: [robots]
      summary: An execution, as the bridge last reported it or as it was recorded
      description: |
        Role: clinician or bridge. Every id of `GET .../executions` can be fetched: an
        execution on a robot as the bridge last reported it (state, progress, tracking error,
        missed cycles, abort reason); one recorded by its outcome only (`POST .../executions`
        without `robot`) as it was recorded. Its tracking figure is 422 figure_unavailable,
        and a cancel 409.
      operationId: getExecution
      responses:
        "200":
          description: The execution.
          content:
            application/json:
              schema:
                oneOf:
                  - $ref: "#/components/schemas/RobotExecution"
                  - $ref: "#/components/schemas/Execution"
        default: { $ref: "#/components/responses/Problem" }
  /v1/patients/{patient_id}/tasks/{task}/executions/{execution_id}/tracking.svg:
    parameters:
      - $ref: "#/components/parameters/PatientId"
      - $ref: "#/components/parameters/Task"
      - $ref: "#/components/parameters/ExecutionId"
    get:
      tags: [plots]
      summary: Commanded against measured joints of an execution
      description: |
        Role: clinician. One panel per joint (deg), the gap between commanded and measured
        shaded; from the trace the bridge reports with the execution's end (422
        figure_unavailable before).
      operationId: plotTracking
      responses:
        "200": { $ref: "#/components/responses/Svg" }
        default: { $ref: "#/components/responses/Problem" }
  /v1/patients/{patient_id}/tasks/{task}/executions/{execution_id}/cancel:
    parameters:
      - $ref: "#/components/parameters/PatientId"
      - $ref: "#/components/parameters/Task"
      - $ref: "#/components/parameters/ExecutionId"
    post:
      tags: [robots]
      summary: Cancel an execution
      description: |
        Role: clinician or bridge. A queued execution is cancelled at once; a running one is
        flagged (`stop_requested`) and the bridge holds position and reports it `cancelled`
        on its next poll. 409 if it has already ended.
      operationId: cancelExecution
      responses:
        "200":
          description: The execution after the request.
          content:
            application/json:
              schema: { $ref: "#/components/schemas/RobotExecution" }
        default: { $ref: "#/components/responses/Problem" }
  /v1/patients/{patient_id}/tasks/{task}/executions/{execution_id}/objects:
    parameters:
      - $ref: "#/components/parameters/PatientId"
      - $ref: "#/components/parameters/Task"
      - $ref: "#/components/parameters/ExecutionId"
    post:
      tags: [robots]
      summary: Where objects of a live execution stand now
      description: |
        Role: clinician or bridge (the clinician's app, or a perception process with a key of
        the clinic). The update is stored with its sequence number (the given one, which must
        be newer than every earlier update's of this execution, else 409 as stale; or
        microseconds since the Unix epoch) and the robot's bridge hands it to the running
        movement on its next poll: each subtask whose goal follows the object re-targets
        smoothly, finished subtasks are not replayed, and a target the arm cannot reach stops
        the execution (`target_unreachable`). 409 for a streamed execution, or one that has
        ended; 422 invalid_objects for a name that is not one of the activity's objects or a
        position that is not 3 finite numbers within 3 m of the base.
      operationId: moveObjects
      requestBody:
        required: true
        content:
          application/json:
            schema: { $ref: "#/components/schemas/ObjectsUpdate" }
      responses:
        "200":
          description: The execution with its objects as updated.
          content:
            application/json:
              schema: { $ref: "#/components/schemas/RobotExecution" }
        default: { $ref: "#/components/responses/Problem" }
  /v1/patients/{patient_id}/tasks/{task}/recordings:
    parameters:
      - $ref: "#/components/parameters/PatientId"
      - $ref: "#/components/parameters/Task"
    post:
      tags: [robots]
      summary: Record a guided demonstration on a robot
      description: |
        Role: clinician. The robot's bridge starts recording msrJntPos and msrCartPos at the
        KRC's rate while the KRC is in monitor mode, until stopped (or `max_seconds`), then
        uploads the trial, which is learned like an upload with the given options. With
        `objects` (where they stand while recording) it is a demonstration of the task's
        activity like an uploaded one, and plans for moved objects; objects for a task that is
        no activity are refused now (`not_an_activity`). Its subtasks are cut at `boundaries`
        when given (one list: the recording is one trial; as many as the activity needs), else
        at the marks set while it records (`POST .../marks`), else automatically.
      operationId: startRecording
      requestBody:
        required: true
        content:
          application/json:
            schema: { $ref: "#/components/schemas/StartRecording" }
      responses:
        "201":
          description: Requested.
          headers:
            Location:
              schema: { type: string }
          content:
            application/json:
              schema: { $ref: "#/components/schemas/RobotRecording" }
        default: { $ref: "#/components/responses/Problem" }
  /v1/patients/{patient_id}/tasks/{task}/recordings/{recording_id}:
    parameters:
      - $ref: "#/components/parameters/PatientId"
      - $ref: "#/components/parameters/Task"
      - $ref: "#/components/parameters/RecordingId"
    get:
      tags: [robots]
      summary: A recording and the demonstration it became
      description: "Role: clinician."
      operationId: getRecording
      responses:
        "200":
          description: The recording.
          content:
            application/json:
              schema: { $ref: "#/components/schemas/RobotRecording" }
        default: { $ref: "#/components/responses/Problem" }
  /v1/patients/{patient_id}/tasks/{task}/recordings/{recording_id}/stop:
    parameters:
      - $ref: "#/components/parameters/PatientId"
      - $ref: "#/components/parameters/Task"
      - $ref: "#/components/parameters/RecordingId"
    post:
      tags: [robots]
      summary: Stop a recording (the bridge uploads what it has)
      description: "Role: clinician. A recording not yet begun fails at once (`stopped_before_start`). 409 if it has already ended."
      operationId: stopRecording
      responses:
        "200":
          description: The recording after the request.
          content:
            application/json:
              schema: { $ref: "#/components/schemas/RobotRecording" }
        default: { $ref: "#/components/responses/Problem" }
  /v1/patients/{patient_id}/tasks/{task}/recordings/{recording_id}/marks:
    parameters:
      - $ref: "#/components/parameters/PatientId"
      - $ref: "#/components/parameters/Task"
      - $ref: "#/components/parameters/RecordingId"
    post:
      tags: [robots]
      summary: Mark that a subtask ends now (while recording)
      description: |
        Role: clinician. The clinician's app marks the end of a subtask (and the start of the
        next) as the patient or therapist reaches it; the uploaded trial is cut at the marks.
        A mark is the time since the bridge reported that the recording began, on the
        service's clock (within the bridge's 20 ms event interval and one network delay of the
        recorded time). 409 `conflict` while the robot has not begun recording or after it
        ended, for a recording started with `boundaries`, for a mark within 0.25 s of the
        previous one (a double press), and for more marks than the activity has subtasks less
        one. Marks after the recording's last sample are left out (the recording's `detail`
        says so). No body.
      operationId: markRecording
      responses:
        "200":
          description: The recording with its marks.
          content:
            application/json:
              schema: { $ref: "#/components/schemas/RobotRecording" }
        default: { $ref: "#/components/responses/Problem" }
  /v1/robots/{robot}/work:
    parameters:
      - $ref: "#/components/parameters/Robot"
    get:
      tags: [robots]
      summary: The robot's unfinished executions and recordings (the bridge polls this)
      description: |
        Role: bridge. Oldest first. The bridge polls (default every 200 ms) rather than
        holding a stream: the service stays request/response, either side may restart and
        the next poll resynchronises from stored state, and it passes any proxy.
      operationId: robotWork
      responses:
        "200":
          description: Work.
          content:
            application/json:
              schema:
                type: object
                required: [executions, recordings]
                properties:
                  executions:
                    type: array
                    items: { $ref: "#/components/schemas/RobotExecution" }
                  recordings:
                    type: array
                    items: { $ref: "#/components/schemas/RobotRecording" }
        default: { $ref: "#/components/responses/Problem" }
  /v1/robots/{robot}/executions/{execution_id}:
    parameters:
      - $ref: "#/components/parameters/Robot"
      - $ref: "#/components/parameters/ExecutionId"
    put:
      tags: [robots]
      summary: The bridge reports an execution
      description: |
        Role: bridge. States follow queued -> running -> succeeded | aborted | cancelled |
        failed. A state not in the schema's list is 400 malformed_json; a job state out of
        that order (queued, a recording's state), or a report after the end, is 409. A final
        state also writes the execution to the patient's database.
      operationId: reportExecution
      requestBody:
        required: true
        content:
          application/json:
            schema: { $ref: "#/components/schemas/ExecutionReport" }
      responses:
        "200":
          description: The execution after the report.
          content:
            application/json:
              schema: { $ref: "#/components/schemas/RobotExecution" }
        default: { $ref: "#/components/responses/Problem" }
  /v1/robots/{robot}/executions/{execution_id}/live:
    parameters:
      - $ref: "#/components/parameters/Robot"
      - $ref: "#/components/parameters/ExecutionId"
    get:
      tags: [robots]
      summary: What the bridge runs for a live execution
      description: |
        Role: bridge. The task's learned activity in the form the bridge executes (versioned),
        the patient's coupling constants for the task, where the objects stand now (the start
        request's positions with every update since, and the newest update's sequence), and
        the execution's object-update secret. 409 for a streamed execution or one that has
        ended; 422 live_unavailable when the task cannot run live.
      operationId: liveStart
      responses:
        "200":
          description: The live start.
          content:
            application/json:
              schema: { $ref: "#/components/schemas/LiveStart" }
        default: { $ref: "#/components/responses/Problem" }
  /v1/robots/{robot}/recordings/{recording_id}:
    parameters:
      - $ref: "#/components/parameters/Robot"
      - $ref: "#/components/parameters/RecordingId"
    put:
      tags: [robots]
      summary: The bridge reports a recording (and uploads its trial)
      description: |
        Role: bridge. `recording` once it has begun, `failed` with a reason, or `uploaded`
        with the trial, which is validated and learned like an upload; a trial that cannot
        be learned fails the recording (422 with the problem). A state not in the schema's
        list is 400 malformed_json; a job state out of order, or a report after the end, is
        409.
      operationId: reportRecording
      requestBody:
        required: true
        content:
          application/json:
            schema: { $ref: "#/components/schemas/RecordingReport" }
      responses:
        "200":
          description: The recording after the report.
          content:
            application/json:
              schema: { $ref: "#/components/schemas/RobotRecording" }
        default: { $ref: "#/components/responses/Problem" }

  /v1/robots/{robot}/link:
    parameters:
      - $ref: "#/components/parameters/Robot"
    put:
      tags: [robots]
      summary: The bridge reports its FRI link
      description: |
        Role: bridge. About once a second, and at once when the link's state, quality or
        controller changes. Replaces the robot's previous report. A device's telemetry, not
        patient data: not audited. 422 invalid_field when the report does not hold together
        (a link with a session names its quality, controller and cycle; one without names
        none of them).
      operationId: reportLink
      requestBody:
        required: true
        content:
          application/json:
            schema: { $ref: "#/components/schemas/LinkReport" }
      responses:
        "200":
          description: The link as now stored.
          content:
            application/json:
              schema: { $ref: "#/components/schemas/RobotLink" }
        default: { $ref: "#/components/responses/Problem" }
    get:
      tags: [robots]
      summary: The robot's FRI link, as its bridge last reported it
      description: |
        Role: clinician or bridge. Is the robot's controller connected (`no_measurements`
        when no measurement comes, the controller fell silent or closed FRI), in monitor or
        command mode, at which quality, and how clean the link has been. `current` is false
        when the report is older than three of the bridge's report intervals: the bridge, or
        the network to it, is gone. 404 unknown_robot before its bridge ever reported.
      operationId: getLink
      responses:
        "200":
          description: The link.
          content:
            application/json:
              schema: { $ref: "#/components/schemas/RobotLink" }
        default: { $ref: "#/components/responses/Problem" }

components:
  securitySchemes:
    bearer:
      type: http
      scheme: bearer
  parameters:
    ClinicId:
      name: clinic_id
      in: path
      required: true
      schema: { type: string, format: uuid }
    PatientId:
      name: patient_id
      in: path
      required: true
      schema: { type: string, format: uuid }
    Task:
      name: task
      in: path
      required: true
      description: The activity, e.g. drinking, eating, pouring, or a name the clinic chooses.
      schema: { type: string, pattern: "^[a-z0-9_-]{1,64}$" }
    ActivityName:
      name: activity
      in: path
      required: true
      description: drinking, eating, pouring, or a name the clinic chooses.
      schema: { type: string, pattern: "^[a-z0-9_-]{1,64}$" }
    ExecutionId:
      name: execution_id
      in: path
      required: true
      schema: { type: string, format: uuid }
    RecordingId:
      name: recording_id
      in: path
      required: true
      schema: { type: string, format: uuid }
    JobId:
      name: job_id
      in: path
      required: true
      schema: { type: string, format: uuid }
    PlotSpace:
      name: space
      in: query
      description: joint (default) or cartesian.
      schema: { type: string, enum: [joint, cartesian] }
    Robot:
      name: robot
      in: path
      required: true
      description: The robot's name within the clinic, e.g. lwr-1.
      schema: { type: string, pattern: "^[a-z0-9_-]{1,64}$" }
    After:
      name: after
      in: query
      description: Entries after this sequence number.
      schema: { type: integer, format: int64 }
    Limit:
      name: limit
      in: query
      schema: { type: integer, minimum: 1, maximum: 1000 }
  responses:
    Svg:
      description: The figure, 800 px wide, text as SVG text (no fonts or scripts needed).
      content:
        image/svg+xml:
          schema: { type: string }
    Problem:
      description: |
        An error. Stable codes: malformed_json, malformed_csv, malformed_body, invalid_parameter,
        not_finite, ragged_array, time_not_increasing, too_few_samples, wrong_joint_count,
        joint_limit_exceeded, sample_rate_out_of_range, no_trials, invalid_boundaries,
        invalid_options, invalid_pose, invalid_field, learning_failed, invalid_plan_request,
        plan_failed, plan_outside_joint_limits, plan_too_fast, plan_too_large, unauthorized, forbidden,
        unknown_patient, unknown_task, unknown_clinic, unknown_key, unknown_demonstration,
        unknown_execution, unknown_recording, unknown_robot, unknown_activity, invalid_objects,
        invalid_activity, invalid_grid, not_an_activity, object_unreachable, path_unreachable,
        unknown_learn_job, figure_unavailable, invalid_trace, fit_above_threshold, over_cost_limit,
        live_unavailable,
        no_route, method_not_allowed, not_acceptable, conflict, body_too_large,
        unsupported_media_type, unavailable, internal.
      content:
        application/problem+json:
          schema: { $ref: "#/components/schemas/Problem" }
    Plan:
      description: The plan.
      headers:
        x-time-step: { schema: { type: string }, description: Seconds between samples. }
        x-columns: { schema: { type: string }, description: "Column names: t, positions, then <name>_vel, <name>_acc." }
        x-rows: { schema: { type: string } }
        x-space: { schema: { type: string } }
        x-subtask-starts: { schema: { type: string }, description: Sample index where each subtask starts. }
        x-demonstration-id: { schema: { type: string }, description: The demonstration the plan was made from. }
        x-primitive-id: { schema: { type: string } }
        x-object-distance: { schema: { type: string }, description: "Metres between the requested object positions and the recorded ones (requests with objects)." }
      content:
        application/json:
          schema: { $ref: "#/components/schemas/Plan" }
        text/csv:
          schema: { type: string }
        application/octet-stream:
          schema: { type: string, format: binary }
  schemas:
    LearnJob:
      type: object
      required: [id, task, state, done, total, progress]
      properties:
        id: { type: string, format: uuid }
        task: { type: string }
        state: { type: string, enum: [running, succeeded, failed] }
        done: { type: integer, minimum: 0 }
        total: { type: integer, minimum: 0 }
        progress: { type: number, minimum: 0, maximum: 1 }
        summary: { $ref: "#/components/schemas/TaskSummary" }
        error:
          type: object
          required: [status, code, detail]
          properties:
            status: { type: integer }
            code: { type: string }
            detail: { type: string }
    Problem:
      type: object
      required: [type, title, status, code, detail]
      properties:
        type: { type: string }
        title: { type: string }
        status: { type: integer }
        code: { type: string }
        detail: { type: string }
        subtask: { type: integer, description: "Refusals: the subtask (from 0)." }
        subtask_name: { type: string }
        joint: { type: [integer, "null"], description: "Refusals: the joint (1-7)." }
        object: { type: [string, "null"], description: "Refusals: the unreachable object." }
        excess: { type: number, description: "Refusals: by how much the limit or workspace is exceeded, in excess_unit." }
        excess_unit: { type: string, enum: [m, deg, deg/s, deg/s^2] }
        constraint: { type: [string, "null"], enum: [turn, tilt, reach, null], description: "object_unreachable: the activity's grasp constraint that stands in the way: turn (the hand would have to turn further about the object's axis than allowed), tilt (the object would have to lean further than allowed), reach (out of reach whatever the grasp); excess says by how much (deg, or m for reach)." }
        time_s: { type: [number, "null"], description: "Refusals: seconds from the plan's start." }
        feasible_duration_s: { type: [number, "null"], description: "Refusals: a total duration within every limit, if one exists." }
        max_nde: { type: number, description: "fit_above_threshold: the learn's threshold (fraction, NDE max)." }
        dimensions:
          type: array
          description: "fit_above_threshold: every dimension that misses the threshold by more than a negligible error (0.1 deg, 0.1 mm)."
          items:
            type: object
            required: [subtask, space, name, kernels, nde_max, error_max, error_unit]
            properties:
              subtask: { type: integer }
              space: { type: string, enum: [joint, cartesian] }
              name: { type: string }
              kernels: { type: integer }
              nde_max: { type: number }
              error_max: { type: number, description: "The largest error itself, in error_unit." }
              error_unit: { type: string, enum: [deg, mm] }
    GraspChange:
      type: object
      description: How a grasp of a moved object differs from the demonstrated one, within what the activity allows.
      required: [turn_deg, tilt_deg]
      properties:
        turn_deg: { type: number, description: "Turned about the object's axis, deg (signed)." }
        tilt_deg: { type: number, description: "The object leaning from upright, deg." }
        tilt_toward_deg: { type: number, description: "The direction its top leans toward, deg about the vertical from the base's x axis." }
    Status:
      type: object
      required: [status]
      properties:
        status: { type: string }
    NewClinic:
      type: object
      additionalProperties: false
      required: [name]
      properties:
        name: { type: string, minLength: 1, maxLength: 100 }
    Clinic:
      type: object
      required: [id, name, created_at]
      properties:
        id: { type: string, format: uuid }
        name: { type: string }
        created_at: { type: string }
    NewKey:
      type: object
      additionalProperties: false
      required: [role]
      properties:
        role: { type: string, enum: [clinician, bridge] }
        label: { type: string, minLength: 1, maxLength: 100 }
    KeyRecord:
      type: object
      required: [id, role, label, created_at, revoked_at]
      properties:
        id: { type: string }
        role: { type: string, enum: [admin, clinician, bridge] }
        label: { type: string }
        created_at: { type: string }
        revoked_at: { type: [string, "null"] }
    CreatedKey:
      allOf:
        - $ref: "#/components/schemas/KeyRecord"
        - type: object
          required: [key, clinic_id]
          properties:
            key: { type: string, description: The key itself. Shown only here. }
            clinic_id: { type: string, format: uuid }
    AuditEntry:
      type: object
      required: [seq, at, actor, role, action, resource, request_id, detail, hash]
      properties:
        seq: { type: integer }
        at: { type: string }
        actor: { type: string, description: Key id of the caller. }
        role: { type: string }
        action: { type: string, description: "create, read, plan, plan_refused (a plan or generalisation check that read the model and was refused), export, erase, relearn, revoke" }
        resource: { type: string }
        request_id: { type: [string, "null"] }
        detail:
          type: [string, "null"]
          description: >-
            What else the action needs said. Identical reads (same key, role, action and
            resource) audited in one batch (the audit writer's 20 ms window, at most 1000 reads)
            are one entry: its `at` and `request_id` are the first read's, and its detail is
            JSON text `{"reads": n, "at": [...], "request_id": [...]}` with every read's time
            and request id in order. A single read has no detail.
        hash:
          type: [string, "null"]
          description: >-
            The row's link in its log's hash chain, hex: SHA-256 of the previous row's hash (32
            zero bytes for the first row) and this row's fields (at, actor, role, action,
            resource, request_id, detail; each 0 for null, or 1, its UTF-8 length as 8 bytes
            big-endian and its bytes). A client can check the chain, and keep the last hash
            to compare with a later listing. null only for a row written without one behind
            the service's back (`dmp-planner audit verify` reports it).
    AuditPage:
      type: object
      required: [entries]
      properties:
        entries:
          type: array
          items: { $ref: "#/components/schemas/AuditEntry" }
    NewPatient:
      type: object
      additionalProperties: false
      properties:
        label: { type: string, minLength: 1, maxLength: 100, description: The clinic's pseudonym for the patient. }
    Patient:
      type: object
      required: [id, label, created_at]
      properties:
        id: { type: string, format: uuid }
        label: { type: string }
        created_at: { type: string }
    TaskListing:
      type: object
      required: [task, primitive_id, demonstration_id, learned_at, subtasks, parameter_bytes]
      properties:
        task: { type: string }
        primitive_id: { type: string, format: uuid }
        demonstration_id: { type: string, format: uuid }
        learned_at: { type: string }
        subtasks: { type: integer }
        parameter_bytes: { type: integer }
    PatientDetail:
      allOf:
        - $ref: "#/components/schemas/Patient"
        - type: object
          required: [tasks, database_bytes, parameter_bytes]
          properties:
            tasks:
              type: array
              items: { $ref: "#/components/schemas/TaskListing" }
            database_bytes: { type: integer }
            parameter_bytes: { type: integer }
    LearnSettings:
      type: object
      additionalProperties: false
      properties:
        layout: { type: string, enum: [equal, optimized, equal-phase], default: equal, description: "equal (in normalised time; the measured best), optimized (the paper's, at the critical points) or equal-phase (the paper's baseline)." }
        regression: { type: string, enum: [lwr, ls], default: ls }
        kernels: { type: [integer, "null"], minimum: 2, maximum: 500, description: "A fixed count; absent searches per dimension (for an activity, each subtask's hand path then refitted with more kernels until its rollout keeps the demonstration's speed profile, up to max_kernels)." }
        max_nde: { type: number, exclusiveMinimum: 0, maximum: 1, default: 0.05 }
        max_kernels: { type: integer, minimum: 2, maximum: 500, default: 100 }
        cutoff_hz: { type: [number, "null"], exclusiveMinimum: 0, default: 20, description: "Low-pass cut-off; null disables it." }
        spaces:
          type: array
          minItems: 1
          items: { type: string, enum: [joint, cartesian] }
          default: [joint, cartesian]
        samples: { type: [integer, "null"], minimum: 10, maximum: 10000, description: "Samples per averaged subtask; at most as many as the longest trial has, and over all subtasks at most the role's learn_samples (422 over_cost_limit). Absent: the longest trial's, scaled down to learn_samples." }
        keep_poor_fit: { type: boolean, default: false, description: "Store the primitive even where a dimension misses max_nde by more than a negligible error; otherwise such a learn is refused, 422 fit_above_threshold, with every such dimension's figures." }
        coupling: { $ref: "#/components/schemas/CouplingSettings" }
    Trial:
      type: object
      additionalProperties: false
      required: [t, joints]
      properties:
        t:
          type: array
          description: Seconds, strictly increasing.
          items: { type: number }
        joints:
          type: array
          description: One row of 7 joint angles (rad) per sample.
          items:
            type: array
            minItems: 7
            maxItems: 7
            items: { type: number }
        pose:
          type: array
          description: "Optional flange pose per sample: x, y, z (m), qw, qx, qy, qz."
          items:
            type: array
            minItems: 7
            maxItems: 7
            items: { type: number }
        names:
          type: array
          description: The joints' column names, 1 to 64 printable characters each (default j1..j7).
          minItems: 7
          maxItems: 7
          items: { type: string, minLength: 1, maxLength: 64, pattern: "^[^\\u0000-\\u001F\\u007F-\\u009F]*[^\\s\\u0000-\\u001F\\u007F-\\u009F][^\\u0000-\\u001F\\u007F-\\u009F]*$" }
    Upload:
      type: object
      additionalProperties: false
      required: [trials]
      properties:
        trials:
          type: array
          minItems: 1
          maxItems: 50
          items: { $ref: "#/components/schemas/Trial" }
        boundaries: { $ref: "#/components/schemas/Boundaries" }
        objects:
          type: [object, "null"]
          description: Object positions at recording time, e.g. {"glass":[0.5,0.1,0.8]}.
        options: { $ref: "#/components/schemas/LearnSettings" }
    Relearn:
      type: object
      additionalProperties: false
      properties:
        options: { $ref: "#/components/schemas/LearnSettings" }
        boundaries: { $ref: "#/components/schemas/Boundaries" }
    Boundaries:
      description: |
        Where the subtasks meet, seconds from each trial's first sample, increasing and inside
        the trial: one list for every trial, or one list per trial in the order of the trials
        (all of the same length). Absent or null: each trial is cut automatically.
      anyOf:
        - type: "null"
        - type: array
          items: { type: number }
        - type: array
          items: { type: array, items: { type: number } }
    DimensionSummary:
      type: object
      required: [space, name, kernels, nde_max, nde_rms, msi, normaliser, bytes]
      properties:
        space: { type: string, enum: [joint, cartesian] }
        name: { type: string }
        kernels: { type: integer }
        nde_max: { type: [number, "null"], description: Largest error over the normaliser (fraction). }
        nde_rms: { type: [number, "null"] }
        msi: { type: [number, "null"], description: Motion style index. }
        normaliser: { type: string, description: "goal-offset or range-of-motion" }
        bytes: { type: integer, description: 4 bytes per parameter. }
    SubtaskSummary:
      type: object
      required: [index, t_start, t_end, samples, bytes, dimensions]
      properties:
        index: { type: integer }
        t_start: { type: number }
        t_end: { type: number }
        samples: { type: [integer, "null"], description: "Samples the subtask was learned on: the trials averaged onto this many (at most the role's learn_samples over all subtasks)." }
        bytes: { type: integer }
        dimensions:
          type: array
          items: { $ref: "#/components/schemas/DimensionSummary" }
    TaskSummary:
      type: object
      required: [patient_id, task, primitive_id, demonstration_id, learned_at, options, subtasks, parameter_bytes, database_bytes]
      properties:
        patient_id: { type: string, format: uuid }
        task: { type: string }
        primitive_id: { type: string, format: uuid }
        demonstration_id: { type: string, format: uuid }
        learned_at: { type: string }
        options: { type: object }
        subtasks:
          type: array
          items: { $ref: "#/components/schemas/SubtaskSummary" }
        parameter_bytes: { type: integer, description: "Eq. 14: 4 bytes per parameter over all subtasks and dimensions." }
        database_bytes: { type: integer, description: The patient's whole database file. }
    PlanRequest:
      type: object
      additionalProperties: false
      properties:
        space: { type: [string, "null"], enum: [joint, cartesian, null] }
        start:
          type: [array, "null"]
          description: 7 joints (rad), or x, y, z, qw, qx, qy, qz for cartesian.
          items: { type: number }
        start_joints:
          type: [array, "null"]
          description: Instead of start, the robot's current joints (rad); a cartesian plan starts at their flange pose.
          items: { type: number }
        goal:
          type: [array, "null"]
          items: { type: number }
        goals:
          type: [array, "null"]
          description: A goal per subtask; null keeps the recorded one. `goal` overrides the last.
          items:
            type: [array, "null"]
            items: { type: number }
        objects:
          type: [object, "null"]
          description: Where the activity's objects stand now, name to [x, y, z] (m, base frame). Goals attached to an object move with it; the demonstration recorded nearest is used. Not with goals.
          additionalProperties:
            type: array
            items: { type: number }
        joint_setpoints: { type: [boolean, "null"], description: "Cartesian plans only: give the joint setpoints (inverse kinematics of every sample) in the response; default true. They are computed and checked against every joint limit either way." }
        on_too_fast: { type: [string, "null"], enum: [slow, refuse, null], description: "What a plan too fast for the robot's velocity or acceleration limits at the asked pace becomes: slow (the default: each subtask that is too fast slowed, its speed profile's shape kept, to the fastest timing within the limits; time_scale says by how much) or refuse (422 plan_too_fast with a feasible_duration_s)." }
        duration: { type: [number, "null"], exclusiveMinimum: 0 }
        dt: { type: [number, "null"], exclusiveMinimum: 0 }
        generalisation: { type: [string, "null"], enum: [paper, offset, similarity, null], description: "How moved goals are reached: similarity (the demonstrated path moved, turned about the vertical, tilted and scaled as a whole so its start and goal land on the new ones, which keeps its speed profile; the default), offset (the demonstrated movement plus the start and goal offsets blended by a minimum-jerk ramp) or paper (eq. 2, the forcing term scaled by g - y0)." }
    Plan:
      type: object
      required: [space, dt, samples, names, velocity_names, acceleration_names, subtask_starts, times, position, velocity, acceleration]
      properties:
        space: { type: string, enum: [joint, cartesian] }
        dt: { type: number }
        samples: { type: integer }
        names:
          type: array
          description: "Position columns: j1..j7, or x, y, z, qw, qx, qy, qz."
          items: { type: string }
        velocity_names:
          type: array
          description: "Velocity columns: j1_vel..j7_vel, or vx, vy, vz, wx, wy, wz."
          items: { type: string }
        acceleration_names:
          type: array
          description: "Acceleration columns: j1_acc..j7_acc (none for cartesian)."
          items: { type: string }
        subtask_starts:
          type: array
          items: { type: integer }
        times:
          type: array
          items: { type: number }
        position:
          type: array
          description: One row per sample.
          items: { type: array, items: { type: number } }
        velocity:
          type: array
          items: { type: array, items: { type: number } }
        acceleration:
          type: array
          items: { type: array, items: { type: number } }
        path_bend_m: { type: number, description: "A cartesian plan: how far its path was bent away from the robot's shoulder (a raised-cosine bump inside one subtask, ends unchanged) to keep the elbow within its range, m; 0 when it was not." }
        time_scale:
          type: array
          description: Per subtask, how much slower than asked it was planned to stay within the joint velocity and acceleration limits (its duration over its share of the asked one; 1 as asked).
          items: { type: number }
        duration_s: { type: number, description: "The plan's duration, s (the asked one, longer where a subtask was slowed)." }
        joint_space_subtasks:
          type: array
          description: A cartesian plan's subtasks whose hand path the arm could not follow at any grasp tried, followed in joint space instead (their cartesian columns are the hand's pose along the joint path). Absent when none.
          items: { type: integer }
        setpoints:
          type: object
          description: A cartesian plan's joint setpoints (unless joint_setpoints is false).
          required: [names, position, velocity]
          properties:
            names: { type: array, items: { type: string } }
            position: { type: array, items: { type: array, items: { type: number } } }
            velocity: { type: array, items: { type: array, items: { type: number } } }
        activity:
          type: object
          description: The activity's subtasks and where each should leave the hand (tasks learned with object positions).
          required: [activity, generalisation, subtasks]
          properties:
            activity: { type: string }
            generalisation: { type: string, enum: [paper, offset, similarity], description: How the moved goals were reached. }
            subtasks:
              type: array
              items:
                type: object
                required: [name, object, moved, target]
                properties:
                  name: { type: string }
                  object: { type: [string, "null"] }
                  moved: { type: boolean }
                  target: { type: array, description: "x, y, z (m), qw, qx, qy, qz", items: { type: number } }
                  grasp: { $ref: "#/components/schemas/GraspChange" }
        selection:
          type: object
          description: The demonstration the plan was made from (the lookup table's answer).
          required: [demonstration_id, primitive_id, recorded_objects, distance_m, candidates]
          properties:
            demonstration_id: { type: string, format: uuid }
            primitive_id: { type: string, format: uuid }
            recorded_objects: { type: object, additionalProperties: { type: array, items: { type: number } } }
            distance_m: { type: [number, "null"] }
            candidates: { type: integer, description: Demonstrations at distinct object positions the choice was made from. }
    SubtaskTemplate:
      type: object
      additionalProperties: false
      required: [name, goal]
      properties:
        name: { type: string, minLength: 1, maxLength: 100 }
        goal:
          oneOf:
            - type: object
              additionalProperties: false
              required: [kind, place]
              properties:
                kind: { const: fixed }
                place: { type: string, minLength: 1, maxLength: 100 }
            - type: object
              additionalProperties: false
              required: [kind, object]
              properties:
                kind: { const: object }
                object: { type: string, minLength: 1, maxLength: 100 }
                grasp:
                  type: object
                  description: "What the task needs of the grasp, and so what the planner may change when the demonstrated grasp cannot reach the object: default tilt_deg 10, turn_deg 60."
                  additionalProperties: false
                  required: [tilt_deg, turn_deg]
                  properties:
                    tilt_deg: { type: number, minimum: 0, maximum: 45, description: "How far the object's axis may lean from upright while held, deg." }
                    turn_deg: { type: number, minimum: 0, maximum: 180, description: "How far the hand may turn about the object's vertical axis from the demonstrated grasp, either way, deg." }
    ActivityDefinition:
      type: object
      additionalProperties: false
      required: [subtasks]
      properties:
        subtasks:
          type: array
          minItems: 1
          maxItems: 20
          items: { $ref: "#/components/schemas/SubtaskTemplate" }
    Activity:
      type: object
      required: [name, builtin, subtasks, objects, created_at, updated_at]
      properties:
        name: { type: string }
        builtin: { type: boolean }
        subtasks:
          type: array
          items: { $ref: "#/components/schemas/SubtaskTemplate" }
        objects: { type: array, items: { type: string } }
        created_at: { type: [string, "null"] }
        updated_at: { type: [string, "null"] }
    CheckSpec:
      type: object
      additionalProperties: false
      properties:
        grid:
          type: object
          additionalProperties: false
          properties:
            size: { type: integer, description: "Positions per side, odd, 3-11 (default 5).", minimum: 3, maximum: 11 }
            spacing_m: { type: number, description: "Default 0.1.", exclusiveMinimum: 0, maximum: 0.5 }
        space: { type: [string, "null"], enum: [joint, cartesian, null], description: "Default: the plan endpoint's, cartesian (judged through its joint setpoints: inverse kinematics of every sample); joint plans the joint primitives to the inverse kinematics of the moved goals." }
        duration: { type: [number, "null"], exclusiveMinimum: 0 }
        dt: { type: [number, "null"], exclusiveMinimum: 0 }
        generalisation: { type: [string, "null"], enum: [paper, offset, similarity, null], description: "How the plans reach the moved goals (default: the plan endpoint's, similarity; see PlanRequest)." }
        on_too_fast: { type: [string, "null"], enum: [slow, refuse, null], description: "Default: the plan endpoint's, slow (see PlanRequest). Every position is planned with the plan endpoint's request for it, so the check judges exactly what a bridge would get." }
        criteria:
          type: object
          additionalProperties: false
          properties:
            position_tolerance_m: { type: number, description: "Default 0.01." }
            orientation_tolerance_deg: { type: number, description: "Default 5." }
            min_speed_correlation: { type: number, description: "Default 0.9." }
    CheckReport:
      type: object
      required: [activity, space, generalisation, criteria, recorded_objects, moved_objects, positions, succeeded, success_rate, results]
      properties:
        activity: { type: string }
        space: { type: string, enum: [joint, cartesian] }
        generalisation: { type: string, enum: [paper, offset, similarity] }
        criteria: { type: object }
        recorded_objects: { type: object }
        moved_objects: { type: array, items: { type: string } }
        positions: { type: integer }
        succeeded: { type: integer }
        succeeded_slowed: { type: integer, description: "Successes with a subtask slowed to stay within the velocity and acceleration limits." }
        succeeded_regrasped: { type: integer, description: "Successes with a grasp of a moved object other than the demonstrated one." }
        success_rate: { type: number }
        worst_position_error_m: { type: [number, "null"] }
        worst_orientation_error_deg: { type: [number, "null"] }
        worst_speed_correlation: { type: [number, "null"] }
        worst_velocity_ratio: { type: [number, "null"] }
        results:
          type: array
          items:
            type: object
            required: [displacement_m, objects, success]
            properties:
              displacement_m: { type: array, items: { type: number } }
              objects: { type: object }
              success: { type: boolean }
              refused: { type: [string, "null"] }
              position_error_m: { type: [number, "null"] }
              orientation_error_deg: { type: [number, "null"] }
              speed_correlation: { type: [number, "null"] }
              subtask_correlations: { type: array, items: { type: number }, description: "Every subtask's speed-profile correlation, in order (empty when refused)." }
              subtask_position_errors_m: { type: array, items: { type: number }, description: "Every subtask's end distance of the hand from its target, m, in order (empty when refused)." }
              path_bend_m: { type: [number, "null"], description: "A cartesian plan: how far its path was bent away from the shoulder to keep the elbow in range, m." }
              velocity_ratio: { type: [number, "null"] }
              joint_margin_deg: { type: [number, "null"] }
              duration_s: { type: [number, "null"], description: "The plan's duration, s." }
              time_scale: { type: array, items: { type: number }, description: "Per subtask, how much slower than asked the plan was made (1 as asked)." }
              grasps: { type: array, items: { oneOf: [{ $ref: "#/components/schemas/GraspChange" }, { type: "null" }] }, description: "Per subtask, how the grasp of a moved object's goal differs from the demonstrated one (null for goals that did not move)." }
              joint_space_subtasks: { type: array, items: { type: integer }, description: "Subtasks of a cartesian plan followed in joint space." }
    NewExecution:
      type: object
      additionalProperties: false
      required: [outcome]
      properties:
        outcome: { type: string, enum: [succeeded, failed, aborted] }
        notes: { type: [string, "null"], maxLength: 2000, pattern: "^[^\\u0000-\\u0008\\u000B\\u000C\\u000E-\\u001F\\u007F-\\u009F]*$", description: "Free text: line breaks and tabs, no other control character (such as NUL)." }
    Execution:
      type: object
      required: [id, task, primitive_id, created_at, outcome, notes]
      properties:
        id: { type: string, format: uuid }
        task: { type: string }
        primitive_id: { type: [string, "null"], format: uuid }
        created_at: { type: string }
        outcome: { type: string, enum: [succeeded, failed, aborted] }
        notes: { type: [string, "null"] }
    StartExecution:
      type: object
      additionalProperties: false
      required: [robot]
      properties:
        robot: { type: string, pattern: "^[a-z0-9_-]{1,64}$" }
        mode: { type: string, enum: [streamed, live], default: streamed, description: "streamed: the bridge streams a plan of the service; live: the bridge integrates the learned activity itself, following moved objects and the patient." }
        objects:
          type: [object, "null"]
          description: Where the activity's objects stand now, name to x, y, z (m, robot base frame).
          additionalProperties:
            type: array
            minItems: 3
            maxItems: 3
            items: { type: number }
        start:
          type: [array, "null"]
          description: 7 joints (rad). The bridge plans from the measured pose; a start that is not the measured pose is re-planned from it or refused (bridge configuration).
          items: { type: number }
        goal:
          type: [array, "null"]
          description: 7 joints (rad), the final goal.
          items: { type: number }
        goals:
          type: [array, "null"]
          items:
            type: [array, "null"]
            items: { type: number }
        duration: { type: [number, "null"], exclusiveMinimum: 0 }
    LinkReport:
      type: object
      additionalProperties: false
      required: [state, report_every_s, counters]
      properties:
        state:
          type: string
          enum: [no_measurements, off, monitor, command]
          description: No session with the controller, or the state of its newest plausible measurement.
        quality: { type: [string, "null"], enum: [unacceptable, bad, ok, perfect, null], description: "The controller's quality; with a session only." }
        krc: { type: [string, "null"], description: "The controller answered in the session, IP:port; with a session only." }
        cycle_s: { type: [number, "null"], exclusiveMinimum: 0, maximum: 0.1, description: "The measurement cycle, s; with a session only." }
        report_every_s: { type: number, exclusiveMinimum: 0, maximum: 3600, description: How often the bridge reports, s. }
        counters: { $ref: "#/components/schemas/LinkCounters" }
    LinkCounters:
      type: object
      additionalProperties: false
      description: The link's counters since the bridge started.
      required: [measurements, stale, missed, off_stream, implausible, foreign, rejected, sessions, resyncs, timeouts]
      properties:
        measurements: { type: integer, minimum: 0, description: Measurements from the controller, each answered or judged. }
        stale: { type: integer, minimum: 0, description: Duplicates and measurements overtaken on the way, answered unchanged. }
        missed: { type: integer, minimum: 0, description: Gaps in the controller's counter, measurements that never arrived. }
        off_stream: { type: integer, minimum: 0, description: Counters off the controller's stream, not (yet) confirmed; not answered. }
        implausible: { type: integer, minimum: 0, description: "Measurements that cannot be true (a jump beyond the velocity limits, a value outside the joint ranges): never mirrored, answered unchanged; a motion in command mode stops (implausible_measurement)." }
        foreign: { type: integer, minimum: 0, description: Datagrams from other senders than the session's controller; dropped, never answered. }
        rejected: { type: integer, minimum: 0, description: Datagrams that were not a measurement (length, id, size field, an undefined value). }
        sessions: { type: integer, minimum: 0, description: Sessions begun. }
        resyncs: { type: integer, minimum: 0, description: Of those, begun because the controller's counter restarted. }
        timeouts: { type: integer, minimum: 0, description: Timeouts of the receive watchdog. }
    RobotLink:
      type: object
      description: The newest LinkReport of the robot, when it came, and whether it is current.
      required: [robot, state, report_every_s, counters, reported_at, age_s, current]
      properties:
        robot: { type: string }
        state: { type: string, enum: [no_measurements, off, monitor, command] }
        quality: { type: [string, "null"], enum: [unacceptable, bad, ok, perfect, null] }
        krc: { type: [string, "null"] }
        cycle_s: { type: [number, "null"] }
        report_every_s: { type: number }
        counters: { $ref: "#/components/schemas/LinkCounters" }
        reported_at: { type: string, description: "RFC 3339, UTC." }
        age_s: { type: number, minimum: 0, description: Seconds since the report came. }
        current: { type: boolean, description: Younger than three report intervals. }
    RobotExecution:
      type: object
      required: [id, robot, patient_id, task, request, state, stop_requested, progress, tracking_error, tracking_error_max, missed_cycles, krc_missed_answers, reason, detail, created_at, updated_at]
      properties:
        id: { type: string, format: uuid }
        robot: { type: string }
        patient_id: { type: string, format: uuid }
        task: { type: string }
        request: { type: object, description: The StartExecution as given. }
        state: { type: string, enum: [queued, running, succeeded, aborted, cancelled, failed] }
        stop_requested: { type: boolean, description: A cancel was requested. }
        progress: { type: number, description: "Setpoints sent over setpoints planned, 0..1." }
        tracking_error: { type: [number, "null"], description: "Now: rad (joint mode, largest joint) or m (Cartesian mode, flange position)." }
        tracking_error_max: { type: [number, "null"], description: Largest so far, same unit. }
        missed_cycles: { type: integer, format: int64, minimum: 0, maximum: 9223372036854775807, description: Measurements that never reached the bridge during the execution. }
        krc_missed_answers: { type: integer, format: int64, minimum: 0, maximum: 9223372036854775807, description: Answers the KRC reports missing (its missCounter) during the execution. }
        reason: { type: [string, "null"], description: "Why it ended early: command_mode_lost, power_off, quality_below_threshold, measurements_missing, implausible_measurement, controller_restarted, safety_limit, start_mismatch, not_settled, cancelled, superseded, plan_failed; a live execution also target_unreachable, goal_unreachable, joint_limit, tracking_lost, held_too_long, invalid_input, live_failed." }
        detail: { type: [string, "null"] }
        demonstration_id: { type: [string, "null"] }
        created_at: { type: string }
        updated_at: { type: string }
        objects:
          type: object
          description: A live execution's objects as updated while it runs (absent before the first update).
          additionalProperties: { $ref: "#/components/schemas/ObjectAt" }
        update_key: { type: string, pattern: "^[0-9a-f]{64}$", description: "A live execution's object-update secret (HMAC-SHA256 key of the datagram); only in the 201 that queued it." }
        events: { type: array, items: { type: object }, description: "A live execution's events as its trace records them (see ExecutionTrace); in GET .../executions/{id} once the bridge reported its end." }
        updates: { type: object, description: "A live execution's object-update datagrams, accepted and refused (see ExecutionTrace)." }
    ObjectAt:
      type: object
      additionalProperties: false
      required: [position, sequence]
      properties:
        position: { type: array, minItems: 3, maxItems: 3, items: { type: number }, description: "x, y, z, m, robot base frame." }
        sequence: { type: integer, format: int64, minimum: 0 }
    ObjectsUpdate:
      type: object
      additionalProperties: false
      required: [objects]
      properties:
        objects:
          type: object
          minProperties: 1
          maxProperties: 8
          description: Object name (one of the activity's) to x, y, z (m, robot base frame).
          additionalProperties:
            type: array
            minItems: 3
            maxItems: 3
            items: { type: number }
        sequence: { type: [integer, "null"], format: int64, minimum: 0, description: "Newer than every earlier update's of the execution (microseconds since the Unix epoch of the measurement, say); absent: the service's clock in microseconds." }
    LiveStart:
      type: object
      additionalProperties: false
      required: [program, coupling, objects, objects_sequence, update_key]
      properties:
        program: { type: object, description: "The learned activity as the bridge executes it: version (1), per subtask its name, duration and Cartesian primitive, the binding to the objects, the joint limits." }
        coupling: { $ref: "#/components/schemas/CouplingSettings" }
        objects:
          type: object
          additionalProperties: { type: array, minItems: 3, maxItems: 3, items: { type: number } }
        objects_sequence: { type: integer, format: int64, minimum: 0 }
        update_key: { type: string, pattern: "^[0-9a-f]{64}$" }
    CouplingSettings:
      type: object
      additionalProperties: false
      description: "How a live execution slows and holds with the patient: r = 1 / (1 + alpha_error max(0, e - error_threshold_m)^2 + alpha_force max(0, F - force_threshold_n)^2), e the tracking error, F the flange force against the movement; a hold at hold_error_m or hold_force_n."
      properties:
        error_threshold_m: { type: number, minimum: 0, default: 0.01 }
        alpha_error: { type: number, minimum: 0, default: 10000 }
        force_threshold_n: { type: number, minimum: 0, default: 5 }
        alpha_force: { type: number, minimum: 0, default: 0.04 }
        hold_error_m: { type: number, exclusiveMinimum: 0, default: 0.03 }
        hold_force_n: { type: number, exclusiveMinimum: 0, default: 15 }
        max_hold_s: { type: number, exclusiveMinimum: 0, default: 5 }
        resume_after_s: { type: number, minimum: 0, default: 0.1 }
        slow_down_s: { type: number, exclusiveMinimum: 0, default: 0.015 }
        speed_up_s: { type: number, exclusiveMinimum: 0, default: 0.2 }
    StartRecording:
      type: object
      additionalProperties: false
      required: [robot]
      properties:
        robot: { type: string, pattern: "^[a-z0-9_-]{1,64}$" }
        max_seconds: { type: [number, "null"], exclusiveMinimum: 0, maximum: 600, description: "Default 60." }
        options: { $ref: "#/components/schemas/LearnSettings" }
        boundaries:
          description: "Where the recorded trial's subtasks meet, seconds from its first sample: a list, or a list holding that one list."
          anyOf:
            - type: "null"
            - type: array
              items: { type: number }
            - type: array
              minItems: 1
              maxItems: 1
              items: { type: array, items: { type: number } }
        objects:
          type: [object, "null"]
          description: Where the objects stand while recording, e.g. {"glass":[0.56,0.0,-0.24]}; makes the recording a demonstration of the task's activity.
    RobotRecording:
      type: object
      required: [id, robot, patient_id, task, request, state, stop_requested, reason, detail, demonstration_id, created_at, updated_at]
      properties:
        id: { type: string, format: uuid }
        robot: { type: string }
        patient_id: { type: string, format: uuid }
        task: { type: string }
        request: { type: object }
        state: { type: string, enum: [requested, recording, uploaded, failed] }
        stop_requested: { type: boolean }
        reason: { type: [string, "null"] }
        detail: { type: [string, "null"] }
        demonstration_id: { type: [string, "null"], format: uuid, description: The demonstration the trial became. }
        created_at: { type: string }
        updated_at: { type: string }
        began_at: { type: string, description: "When the bridge reported that the recording began (RFC 3339, the service's clock); absent before." }
        marks: { type: array, items: { type: number }, description: "Marks set while recording, seconds from began_at; absent when there are none." }
    ExecutionReport:
      type: object
      additionalProperties: false
      required: [state]
      properties:
        state: { type: string, enum: [running, succeeded, aborted, cancelled, failed] }
        progress: { type: [number, "null"], minimum: 0 }
        tracking_error: { type: [number, "null"], minimum: 0 }
        tracking_error_max: { type: [number, "null"], minimum: 0 }
        missed_cycles: { type: [integer, "null"], format: int64, minimum: 0, maximum: 9223372036854775807 }
        krc_missed_answers: { type: [integer, "null"], format: int64, minimum: 0, maximum: 9223372036854775807 }
        reason: { type: [string, "null"], maxLength: 200, pattern: "^[^\\u0000-\\u001F\\u007F-\\u009F]*$", description: "One line, no control character." }
        detail: { type: [string, "null"], maxLength: 2000, pattern: "^[^\\u0000-\\u0008\\u000B\\u000C\\u000E-\\u001F\\u007F-\\u009F]*$", description: "Free text: line breaks and tabs, no other control character." }
        trace: { $ref: "#/components/schemas/ExecutionTrace" }
    ExecutionTrace:
      type: object
      additionalProperties: false
      description: What the execution commanded and the robot measured at the same instants (rad); about 100 Hz.
      required: [t, commanded, measured]
      properties:
        t: { type: array, minItems: 2, maxItems: 60000, items: { type: number }, description: "Seconds from the start, strictly increasing." }
        commanded: { type: array, items: { type: array, minItems: 7, maxItems: 7, items: { type: number } } }
        measured: { type: array, items: { type: array, minItems: 7, maxItems: 7, items: { type: number } } }
        events:
          type: array
          maxItems: 2000
          description: "A live execution's events in order: t (s from the start), event, and the event's fields (goal_changed: subtask, object, target; paused: after_s; resumed: held_s; stopped: code, reason; ...)."
          items:
            type: object
            required: [t, event]
            properties:
              t: { type: number, minimum: 0 }
              event: { type: string, enum: [subtask_started, goal_changed, hold_requested, paused, resumed, subtask_finished, stopped, finished] }
        updates:
          type: object
          additionalProperties: false
          description: A live execution's object-update datagrams, accepted and refused by why.
          required: [accepted, foreign, stale, other_execution, malformed]
          properties:
            accepted: { type: integer, minimum: 0 }
            foreign: { type: integer, minimum: 0 }
            stale: { type: integer, minimum: 0 }
            other_execution: { type: integer, minimum: 0 }
            malformed: { type: integer, minimum: 0 }
    RecordingReport:
      type: object
      additionalProperties: false
      required: [state]
      properties:
        state: { type: string, enum: [recording, uploaded, failed] }
        reason: { type: [string, "null"], maxLength: 200, pattern: "^[^\\u0000-\\u001F\\u007F-\\u009F]*$", description: "One line, no control character." }
        detail: { type: [string, "null"], maxLength: 2000, pattern: "^[^\\u0000-\\u0008\\u000B\\u000C\\u000E-\\u001F\\u007F-\\u009F]*$", description: "Free text: line breaks and tabs, no other control character." }
        trial: { $ref: "#/components/schemas/Trial" }
