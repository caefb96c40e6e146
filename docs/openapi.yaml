openapi: 3.1.0
info:
  title: bleedsim-server
  version: 0.1.0
  summary: SPH blood-flow simulation sessions over HTTP and WebSocket.
  description: |
    bleedsim-server hosts simulation sessions of blood bleeding from wounds on skin
    (smoothed-particle hydrodynamics with adsorption and hardening). A client creates a
    session from a scene file, cuts wounds into the skin, runs and pauses it, changes
    parameters while it runs, and watches the blood surface live over a WebSocket.

    Conventions:

    - Units are SI (metres, seconds, kilograms, m^3 for volumes) unless a field says otherwise.
    - Every error is an RFC 9457 problem (`application/problem+json`, schema `Problem`); when
      one field of a request is at fault, `pointer` is its JSON pointer into the request body.
    - Sessions are created paused and do nothing until told to run. They are stepped on a
      small pool of workers a whole frame (1/fps of simulated time) at a time; requests about
      a session are answered by the worker between two frames.
    - Requests that change something (uploads, creating, patching, deleting a session, adding
      a wound, run, pause) need `Authorization: Bearer <token>` when the server was started
      with `--token` (or `BLEEDSIM_TOKEN`); without it they get 401 with
      `WWW-Authenticate: Bearer`. Reading needs no token.
    - A path that exists with another method answers 405 with an `Allow` header; an unknown
      path answers 404. HEAD is answered for every GET route (the header GET would send).
    - Limits, each with a default and a flag: a JSON request body at most 1 MiB
      (`--body-limit`; 413 beyond), an uploaded mesh at most 64 MiB (`--mesh-limit`), a request
      header at most 8 KiB (`--header-limit`; 431), 10 s to send a request's header and 10 s
      for its body (`--header-timeout`, `--body-timeout`; 408), 256 open connections
      (`--max-connections`; 503 with `Retry-After`), 16 sessions (`--max-sessions`; 429),
      200000 particles per session (`--max-particles`), 1 MiB per WebSocket message from a
      client (`--message-limit`). Idle keep-alive connections close after 60 s
      (`--idle-timeout`).
    - Skin meshes in scenes are named relative to the server's `--assets` folder, or by the
      name an upload returned (`uploads/...`); absolute paths, `..` and links leading outside
      are refused.
    - The browser viewer is served as static files at `/` (outside this API).
  license:
    name: See the project's LICENSE file
servers:
  - url: http://127.0.0.1:8080
    description: The default address (loopback, port 8080).
tags:
  - name: health
    description: Liveness, readiness and metrics.
  - name: reference
    description: 'Machine-readable descriptions: this API, the scene parameters, the blades.'
  - name: scenes
    description: Scene files and skin meshes.
  - name: sessions
    description: Hosted simulations and their control.
  - name: meshes
    description: The meshes of a session (skin and blood surface).
  - name: stream
    description: The live WebSocket stream of a session.

paths:
  /healthz:
    get:
      tags: [health]
      operationId: getHealth
      summary: Liveness
      description: Answers 200 as long as the server's I/O loop runs.
      responses:
        '200':
          description: The server is alive.
          content:
            application/json:
              schema:
                type: object
                required: [status]
                properties:
                  status:
                    type: string
                    const: ok
        '431':
          $ref: '#/components/responses/HeaderTooLarge'
        '503':
          $ref: '#/components/responses/TooManyConnections'

  /readyz:
    get:
      tags: [health]
      operationId: getReadiness
      summary: Readiness
      description: Answers 200 once sessions have been restored and the workers run.
      responses:
        '200':
          description: The server takes requests.
          content:
            application/json:
              schema:
                type: object
                required: [status, sessions, max_sessions]
                properties:
                  status:
                    type: string
                    const: ready
                  sessions:
                    type: integer
                    minimum: 0
                    description: Sessions hosted now.
                  max_sessions:
                    type: integer
                    minimum: 1
                    description: The most sessions this server hosts (`--max-sessions`).
        '431':
          $ref: '#/components/responses/HeaderTooLarge'
        '503':
          $ref: '#/components/responses/TooManyConnections'

  /metrics:
    get:
      tags: [health]
      operationId: getMetrics
      summary: Prometheus metrics
      description: |
        The Prometheus text exposition format (version 0.0.4): `bleedsim_sessions`,
        `bleedsim_connections`, `bleedsim_viewers` (gauges); `bleedsim_steps_total`,
        `bleedsim_frames_total`, `bleedsim_frames_sent_total`, `bleedsim_frames_dropped_total`,
        `bleedsim_bytes_sent_total`, `bleedsim_checkpoints_total`,
        `bleedsim_checkpoints_skipped_total`, `bleedsim_http_requests_total{route,method,code}`
        (counters); `bleedsim_step_seconds` (histogram of wall-clock seconds per time step).
      responses:
        '200':
          description: The metrics.
          content:
            text/plain:
              schema:
                type: string
              example: |
                # HELP bleedsim_sessions Sessions hosted.
                # TYPE bleedsim_sessions gauge
                bleedsim_sessions 1
        '431':
          $ref: '#/components/responses/HeaderTooLarge'
        '503':
          $ref: '#/components/responses/TooManyConnections'

  /api/v1/openapi.yaml:
    get:
      tags: [reference]
      operationId: getOpenApi
      summary: This API description
      description: This document (OpenAPI 3.1), as built into the server.
      responses:
        '200':
          description: The API description.
          content:
            application/yaml:
              schema:
                type: string
        '431':
          $ref: '#/components/responses/HeaderTooLarge'
        '503':
          $ref: '#/components/responses/TooManyConnections'

  /api/v1/wire.proto:
    get:
      operationId: getWireProto
      summary: The wire format, proto/bleedsim.proto
      description: |
        The protobuf schema of the stream's messages and of `application/x-protobuf` meshes, as
        the server was built with it; the viewer decodes with it.
      tags: [reference]
      responses:
        '200':
          description: The .proto file.
          content:
            text/plain:
              schema:
                type: string
  /api/v1/schema:
    get:
      tags: [reference]
      operationId: getParameterSchema
      summary: The scene parameter table
      description: |
        Every scene key with its type, default, unit, range and description, in document
        order; the viewer builds its controls from it. `*` in a pointer stands for an index
        into the `blocks` or `wounds` list.
      responses:
        '200':
          description: The parameter table.
          content:
            application/json:
              schema:
                type: array
                items:
                  $ref: '#/components/schemas/Parameter'
        '431':
          $ref: '#/components/responses/HeaderTooLarge'
        '503':
          $ref: '#/components/responses/TooManyConnections'

  /api/v1/blades:
    get:
      tags: [reference]
      operationId: listBlades
      summary: The blade catalogue
      description: The blades a wound may name, in a fixed order (scalpel, razor, knife, glass, serrated).
      responses:
        '200':
          description: The blades.
          content:
            application/json:
              schema:
                type: array
                items:
                  $ref: '#/components/schemas/Blade'
        '431':
          $ref: '#/components/responses/HeaderTooLarge'
        '503':
          $ref: '#/components/responses/TooManyConnections'

  /api/v1/scenes/default:
    get:
      tags: [scenes]
      operationId: getDefaultScene
      summary: The default scene
      description: |
        The built-in default scene (a forearm with a venous knife cut), resolved: every key
        with its value, defaults filled in.
      responses:
        '200':
          description: The resolved default scene.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/Scene'
        '431':
          $ref: '#/components/responses/HeaderTooLarge'
        '503':
          $ref: '#/components/responses/TooManyConnections'

  /api/v1/scenes/check:
    post:
      tags: [scenes]
      operationId: checkScene
      summary: Validate a scene
      description: |
        Validates a scene as POST /api/v1/sessions would, without creating a session, and
        projects its wounds onto the skin. An empty body checks the default scene.
      requestBody:
        required: false
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/Scene'
      responses:
        '200':
          description: The scene is valid; its wounds as projected onto the skin.
          content:
            application/json:
              schema:
                type: object
                required: [ok, wounds]
                properties:
                  ok:
                    type: boolean
                    const: true
                  wounds:
                    type: array
                    items:
                      $ref: '#/components/schemas/WoundInfo'
        '400':
          $ref: '#/components/responses/BadJson'
        '408':
          $ref: '#/components/responses/RequestTimeout'
        '413':
          $ref: '#/components/responses/BodyTooLarge'
        '422':
          $ref: '#/components/responses/InvalidScene'
        '431':
          $ref: '#/components/responses/HeaderTooLarge'
        '503':
          $ref: '#/components/responses/TooManyConnections'

  /api/v1/meshes:
    post:
      tags: [scenes]
      operationId: uploadMesh
      summary: Upload a skin mesh
      description: |
        The body is a mesh file as it is (any Content-Type), at most `--mesh-limit` bytes
        (64 MiB). The server stores it under a name made from its content's CRC-32
        (the same file gives the same name) and returns that name, which scenes use as
        `skin.mesh`.
      security:
        - bearerAuth: []
      parameters:
        - name: name
          in: query
          required: true
          description: The file's name; its extension tells the format.
          schema:
            type: string
            pattern: '\.(obj|ply|stl|glb|fbx|dae|off)$'
          example: arm.obj
      requestBody:
        required: true
        content:
          application/octet-stream:
            schema:
              type: string
              contentMediaType: application/octet-stream
      responses:
        '201':
          description: The mesh was read and stored.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/UploadedMesh'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '408':
          $ref: '#/components/responses/RequestTimeout'
        '413':
          $ref: '#/components/responses/BodyTooLarge'
        '422':
          description: |
            No `name` or one with another extension (pointer `/name`), an empty body, or a
            mesh that cannot be read or is empty or degenerate.
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '431':
          $ref: '#/components/responses/HeaderTooLarge'
        '500':
          $ref: '#/components/responses/InternalError'
        '503':
          $ref: '#/components/responses/TooManyConnections'

  /api/v1/sessions:
    post:
      tags: [sessions]
      operationId: createSession
      summary: Create a session
      description: |
        Builds a simulation of the scene, paused at time 0, and checkpoints it. An empty body
        creates a session of the default scene.
      security:
        - bearerAuth: []
      requestBody:
        required: false
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/Scene'
      responses:
        '201':
          description: The session was created.
          headers:
            Location:
              description: '`/api/v1/sessions/{id}`'
              schema:
                type: string
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/SessionState'
        '400':
          $ref: '#/components/responses/BadJson'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '408':
          $ref: '#/components/responses/RequestTimeout'
        '413':
          $ref: '#/components/responses/BodyTooLarge'
        '422':
          $ref: '#/components/responses/InvalidScene'
        '429':
          description: The server hosts `--max-sessions` sessions already; delete one first.
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '431':
          $ref: '#/components/responses/HeaderTooLarge'
        '500':
          $ref: '#/components/responses/InternalError'
        '503':
          $ref: '#/components/responses/TooManyConnections'
    get:
      tags: [sessions]
      operationId: listSessions
      summary: List sessions
      responses:
        '200':
          description: Every session, in the order of their ids.
          content:
            application/json:
              schema:
                type: object
                required: [sessions]
                properties:
                  sessions:
                    type: array
                    items:
                      $ref: '#/components/schemas/SessionSummary'
        '431':
          $ref: '#/components/responses/HeaderTooLarge'
        '503':
          $ref: '#/components/responses/TooManyConnections'

  /api/v1/sessions/{id}:
    get:
      tags: [sessions]
      operationId: getSession
      summary: A session's state
      description: Run state, simulated time, the latest frame's stats, the wounds and the scene.
      parameters:
        - $ref: '#/components/parameters/SessionId'
      responses:
        '200':
          description: The session state.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/SessionState'
        '404':
          $ref: '#/components/responses/NoSession'
        '431':
          $ref: '#/components/responses/HeaderTooLarge'
        '503':
          $ref: '#/components/responses/TooManyConnections'
    patch:
      tags: [sessions]
      operationId: patchSession
      summary: Change parameters
      description: |
        An RFC 7396 JSON merge patch of the session's resolved scene, applied between two
        frames, also while the session runs: objects merge, other values replace, `null`
        removes a key (it takes its default again). The merged scene is validated as a whole.
        Keys that shape the simulation's set-up (for example the particle spacing or the skin)
        cannot change in an existing session: create a new session for them. A successful
        patch is checkpointed and its state sent to every viewer.
      security:
        - bearerAuth: []
      parameters:
        - $ref: '#/components/parameters/SessionId'
      requestBody:
        required: true
        content:
          application/merge-patch+json:
            schema:
              $ref: '#/components/schemas/ScenePatch'
            example:
              fluid:
                viscosity: 0.005
              hardening:
                time_scale: 400
          application/json:
            schema:
              $ref: '#/components/schemas/ScenePatch'
      responses:
        '200':
          description: The patch was applied; the new state.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/SessionState'
        '400':
          $ref: '#/components/responses/BadJson'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '404':
          $ref: '#/components/responses/NoSession'
        '408':
          $ref: '#/components/responses/RequestTimeout'
        '409':
          description: |
            The patch changes a key that cannot change while a session exists; `pointer`
            names it (for example `/fluid/spacing`). Nothing was changed.
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '413':
          $ref: '#/components/responses/BodyTooLarge'
        '422':
          description: |
            The body is not a JSON object (pointer `/`), or the merged scene is invalid:
            `pointer` names the offending key in the scene. Nothing was changed.
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '431':
          $ref: '#/components/responses/HeaderTooLarge'
        '503':
          $ref: '#/components/responses/TooManyConnections'
    delete:
      tags: [sessions]
      operationId: deleteSession
      summary: Delete a session
      description: |
        Removes the session and its checkpoint. Its viewers get a problem with status 410
        ("Gone") and their streams close.
      security:
        - bearerAuth: []
      parameters:
        - $ref: '#/components/parameters/SessionId'
      responses:
        '204':
          description: The session is gone.
        '401':
          $ref: '#/components/responses/Unauthorized'
        '404':
          $ref: '#/components/responses/NoSession'
        '431':
          $ref: '#/components/responses/HeaderTooLarge'
        '503':
          $ref: '#/components/responses/TooManyConnections'

  /api/v1/sessions/{id}/wounds:
    post:
      tags: [sessions]
      operationId: addWound
      summary: Cut a wound
      description: |
        Adds a wound to the session between two frames: the stroke is projected onto the
        skin and resampled along it at the particle spacing. It is appended to the scene's
        `wounds`, checkpointed with the session, and the new state is sent to every viewer.
      security:
        - bearerAuth: []
      parameters:
        - $ref: '#/components/parameters/SessionId'
      requestBody:
        required: true
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/Wound'
            example:
              stroke: [[-0.02, 0.028, 0.0], [0.0, 0.029, 0.01]]
              blade: scalpel
              bleeding: venous
      responses:
        '201':
          description: The projected wound.
          headers:
            Location:
              description: '`/api/v1/sessions/{id}`, the session the wound belongs to.'
              schema:
                type: string
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/WoundInfo'
        '400':
          $ref: '#/components/responses/BadJson'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '404':
          $ref: '#/components/responses/NoSession'
        '408':
          $ref: '#/components/responses/RequestTimeout'
        '413':
          $ref: '#/components/responses/BodyTooLarge'
        '422':
          description: |
            The wound is invalid; `pointer` is relative to the body (for example `/stroke/1`
            for a stroke point too far from the skin, `/blade` for an unknown blade, `/` when
            the body is not an object).
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '431':
          $ref: '#/components/responses/HeaderTooLarge'
        '503':
          $ref: '#/components/responses/TooManyConnections'

  /api/v1/sessions/{id}/run:
    post:
      tags: [sessions]
      operationId: runSession
      summary: Run a session
      description: |
        Runs the session to a simulated time or for a number of time steps, whichever the
        body gives; an empty body (or `{}`) runs to the scene's `time.duration`. The session
        runs whole frames: it pauses after the first frame that reaches the target. A target
        already reached leaves it paused. The answer comes at once, with the state `running`;
        progress is seen in GET /api/v1/sessions/{id} or on the stream. A run stops early, with
        `problem` set, when the session exceeds `--max-particles` (paused, status 409) or the
        simulation fails (failed, status 500).
      security:
        - bearerAuth: []
      parameters:
        - $ref: '#/components/parameters/SessionId'
      requestBody:
        required: false
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/RunRequest'
            examples:
              until:
                value:
                  until: 2.5
              steps:
                value:
                  steps: 100
      responses:
        '200':
          description: The new state (normally `running`).
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/SessionState'
        '400':
          $ref: '#/components/responses/BadJson'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '404':
          $ref: '#/components/responses/NoSession'
        '408':
          $ref: '#/components/responses/RequestTimeout'
        '409':
          description: The session failed and cannot run; create a new one.
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '413':
          $ref: '#/components/responses/BodyTooLarge'
        '422':
          description: |
            The body is not an object (pointer `/`), has a key other than `until` and `steps`
            (pointer `/<key>`), gives both (pointer `/steps`), or a value out of range
            (pointer `/until` or `/steps`).
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '431':
          $ref: '#/components/responses/HeaderTooLarge'
        '503':
          $ref: '#/components/responses/TooManyConnections'

  /api/v1/sessions/{id}/pause:
    post:
      tags: [sessions]
      operationId: pauseSession
      summary: Pause a session
      description: |
        Pauses the session after the frame in progress and checkpoints it. Pausing a session
        that is not running only checkpoints it.
      security:
        - bearerAuth: []
      parameters:
        - $ref: '#/components/parameters/SessionId'
      responses:
        '200':
          description: The new state.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/SessionState'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '404':
          $ref: '#/components/responses/NoSession'
        '408':
          $ref: '#/components/responses/RequestTimeout'
        '413':
          $ref: '#/components/responses/BodyTooLarge'
        '431':
          $ref: '#/components/responses/HeaderTooLarge'
        '503':
          $ref: '#/components/responses/TooManyConnections'

  /api/v1/sessions/{id}/skin:
    get:
      tags: [meshes]
      operationId: getSkinMesh
      summary: The skin mesh
      description: |
        The session's skin as a triangle mesh with area-weighted vertex normals (hardening 0
        everywhere), in the format the `Accept` header asks for: JSON (no Accept, `*/*` or a
        JSON type), a `bleedsim.wire.Mesh` protobuf, or binary glTF.
      parameters:
        - $ref: '#/components/parameters/SessionId'
        - $ref: '#/components/parameters/MeshEncoding'
      responses:
        '200':
          $ref: '#/components/responses/Mesh'
        '400':
          $ref: '#/components/responses/BadEncoding'
        '404':
          $ref: '#/components/responses/NoSession'
        '406':
          $ref: '#/components/responses/NotAcceptable'
        '431':
          $ref: '#/components/responses/HeaderTooLarge'
        '503':
          $ref: '#/components/responses/TooManyConnections'

  /api/v1/sessions/{id}/mesh:
    get:
      tags: [meshes]
      operationId: getBloodMesh
      summary: The latest blood mesh
      description: |
        The blood surface of the session's current state, with per-vertex hardening (0 fresh
        ... 1 congealed); built on demand when no frame has built it. The format follows the
        `Accept` header as for the skin.
      parameters:
        - $ref: '#/components/parameters/SessionId'
        - $ref: '#/components/parameters/MeshEncoding'
      responses:
        '200':
          $ref: '#/components/responses/Mesh'
        '400':
          $ref: '#/components/responses/BadEncoding'
        '404':
          $ref: '#/components/responses/NoSession'
        '406':
          $ref: '#/components/responses/NotAcceptable'
        '431':
          $ref: '#/components/responses/HeaderTooLarge'
        '503':
          $ref: '#/components/responses/TooManyConnections'

  /api/v1/sessions/{id}/stream:
    get:
      tags: [stream]
      operationId: streamSession
      summary: Live stream (WebSocket)
      description: |
        A WebSocket (RFC 6455) upgrade. Every message is binary protobuf of
        `proto/bleedsim.proto` (package `bleedsim.wire`); permessage-deflate is offered.

        Server to client, `ServerMessage`:
        - `session_state_json`: the session state as GET /api/v1/sessions/{id} gives it, as
          JSON text; sent on connecting and whenever the state changes (run, pause, wound,
          patch, a run reaching its target).
        - `frame`: sequence number, simulated time, the blood mesh (`Mesh`, encoded as
          `encoding` asks) and the frame's `Stats`; the newest frame on connecting, then one
          per simulated frame. A slow reader skips frames: a frame not yet written is replaced
          by the newer one, so no queue grows. State and problem messages are always
          delivered, in order; a reader that falls far behind on them is disconnected.
        - `problem`: type, title, status, detail of an error, for example a rejected command
          (the pointer, if any, is appended to the detail), a run that stopped, or the session
          being deleted (status 410).

        Client to server, `ClientMessage` (at most `--message-limit` bytes, 1 MiB):
        `run` (until or steps, 0 meaning not set), `pause`, `wound` (the JSON of POST
        .../wounds) and `patch` (the JSON merge patch of PATCH /api/v1/sessions/{id}). They act
        as the HTTP routes do; their new state comes as a `session_state_json` message, their
        errors as `problem` messages. When the server has a token, commands need it (in the
        upgrade's `Authorization` header or in `access_token`); without it the stream may
        still be watched and each command gets a 401 problem.

        The server pings idle connections; a peer that does not answer is dropped.
      security:
        - {}
        - bearerAuth: []
        - accessToken: []
      parameters:
        - $ref: '#/components/parameters/SessionId'
        - name: encoding
          in: query
          required: false
          description: How frame meshes are encoded.
          schema:
            type: string
            enum: [meshopt, raw]
            default: meshopt
        - name: lossless
          in: query
          required: false
          description: |
            1: this viewer gets every frame; the session waits while 4 frames are unsent to
            it (`bleedsim submit` uses it). 0 (default): the newest frame wins and a slow
            viewer skips frames.
          schema:
            type: integer
            enum: [0, 1]
            default: 0
        - name: particles
          in: query
          required: false
          description: 1 adds the fluid particles (position, velocity, hardening timer, layer, viscosity) to every frame.
          schema:
            type: integer
            enum: [0, 1]
            default: 0
        - name: access_token
          in: query
          required: false
          description: |
            The server's token, for browsers (whose WebSocket cannot set headers); needed
            for commands when the server has a token.
          schema:
            type: string
        - name: Upgrade
          in: header
          required: true
          schema:
            type: string
            const: websocket
        - name: Connection
          in: header
          required: true
          schema:
            type: string
            example: Upgrade
      responses:
        '101':
          description: Switching Protocols; the WebSocket is open.
        '400':
          $ref: '#/components/responses/BadEncoding'
        '404':
          $ref: '#/components/responses/NoSession'
        '426':
          description: A plain HTTP request, without a WebSocket upgrade.
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '431':
          $ref: '#/components/responses/HeaderTooLarge'
        '503':
          $ref: '#/components/responses/TooManyConnections'

components:
  securitySchemes:
    bearerAuth:
      type: http
      scheme: bearer
      description: |
        The token the server was started with (`--token` or `BLEEDSIM_TOKEN`). A server
        started without one accepts every request without it.
    accessToken:
      type: apiKey
      in: query
      name: access_token
      description: The same token as a query parameter; accepted on the stream only.

  parameters:
    SessionId:
      name: id
      in: path
      required: true
      description: The session's id (12 hexadecimal digits).
      schema:
        type: string
        pattern: '^[0-9a-f]{12}$'
      example: 3f9a0c5e71b2
    MeshEncoding:
      name: encoding
      in: query
      required: false
      description: 'With `Accept: application/x-protobuf`, how the `Mesh` is encoded.'
      schema:
        type: string
        enum: [raw, meshopt]
        default: raw

  responses:
    Mesh:
      description: The mesh, in the format asked for.
      content:
        application/json:
          schema:
            $ref: '#/components/schemas/MeshJson'
        application/x-protobuf:
          schema:
            type: string
            contentMediaType: application/x-protobuf
            description: A serialized `bleedsim.wire.Mesh` (`Accept` may also say `application/protobuf`).
        model/gltf-binary:
          schema:
            type: string
            contentMediaType: model/gltf-binary
            description: |
              glTF 2.0 binary: POSITION, NORMAL, COLOR_0 (the realistic palette of the
              hardening, linear) and `_HARDENING` (float, 0 ... 1) per vertex.
    BadJson:
      description: The body is not valid JSON.
      content:
        application/problem+json:
          schema:
            $ref: '#/components/schemas/Problem'
    InvalidScene:
      description: |
        The scene is invalid; `pointer` names the offending key: an unknown key
        (e.g. `/fluid/colour`), a value out of range, a stroke point too far from the skin
        (e.g. `/wounds/0/stroke/1`), a skin mesh outside the mesh folders or unreadable
        (`/skin/mesh`), blocks holding more than `--max-particles` particles (`/blocks`).
      content:
        application/problem+json:
          schema:
            $ref: '#/components/schemas/Problem'
          example:
            type: about:blank
            title: Unprocessable Content
            status: 422
            detail: 'unknown key; allowed here: spacing, kernel_ratio, rest_density, ...'
            pointer: /fluid/colour
    BadEncoding:
      description: '`encoding` is neither `raw` nor `meshopt`.'
      content:
        application/problem+json:
          schema:
            $ref: '#/components/schemas/Problem'
    Unauthorized:
      description: The server has a token and the request does not carry it.
      headers:
        WWW-Authenticate:
          schema:
            type: string
            const: Bearer
      content:
        application/problem+json:
          schema:
            $ref: '#/components/schemas/Problem'
    NoSession:
      description: There is no session with that id.
      content:
        application/problem+json:
          schema:
            $ref: '#/components/schemas/Problem'
    NotAcceptable:
      description: The `Accept` header asks for none of JSON, protobuf or binary glTF.
      content:
        application/problem+json:
          schema:
            $ref: '#/components/schemas/Problem'
    RequestTimeout:
      description: The request's header or body did not arrive in time (10 s each by default); the connection closes.
      content:
        application/problem+json:
          schema:
            $ref: '#/components/schemas/Problem'
    BodyTooLarge:
      description: The body exceeds the route's limit (`--body-limit`, 1 MiB; uploads `--mesh-limit`, 64 MiB).
      content:
        application/problem+json:
          schema:
            $ref: '#/components/schemas/Problem'
    HeaderTooLarge:
      description: The request header exceeds `--header-limit` (8 KiB).
      content:
        application/problem+json:
          schema:
            $ref: '#/components/schemas/Problem'
    TooManyConnections:
      description: The server has `--max-connections` connections open; retry after the `Retry-After` seconds.
      headers:
        Retry-After:
          schema:
            type: integer
      content:
        application/problem+json:
          schema:
            $ref: '#/components/schemas/Problem'
    InternalError:
      description: The server could not do it (for example, storing a file or setting up a simulation failed).
      content:
        application/problem+json:
          schema:
            $ref: '#/components/schemas/Problem'

  schemas:
    Problem:
      type: object
      description: An RFC 9457 problem.
      required: [type, title, status, detail]
      properties:
        type:
          type: string
          description: A URI reference naming the kind of problem (`about:blank`; the status says it).
          example: about:blank
        title:
          type: string
          description: The status code's reason phrase.
          example: Unprocessable Content
        status:
          type: integer
          description: The HTTP status code.
          example: 422
        detail:
          type: string
          description: What went wrong in this case and what to do about it.
          example: "this point is 30 mm from the skin; stroke points must lie within max_projection_distance (5 mm)"
        pointer:
          type: string
          description: JSON pointer (RFC 6901) of the offending field of the request body; absent when no single field is at fault.
          example: /wounds/0/stroke/1

    Vec3:
      type: array
      items:
        type: number
      minItems: 3
      maxItems: 3
      description: x, y, z.

    Parameter:
      type: object
      description: One scene key of the parameter table.
      required: [pointer, type, default, unit, description]
      properties:
        pointer:
          type: string
          description: JSON pointer of the key; `*` stands for a list index.
          example: /fluid/spacing
        type:
          type: string
          enum: [number, integer, boolean, string, '[x, y, z]', '[number, ...]', '[string, string, string]', '[[x, y, z], ...]']
        default:
          description: The default value; null when it is computed (see the description) or the key is required.
        unit:
          type: string
          description: SI unit; empty when dimensionless.
          example: m
        min:
          type: number
          description: Smallest allowed value (per component); numeric types only.
        max:
          type: number
          description: Largest allowed value (per component); numeric types only.
        choices:
          type: array
          items:
            type: string
          description: The allowed strings, when they are a fixed set.
        description:
          type: string
        live:
          type: boolean
          description: Whether PATCH may change the key in an existing session.

    Blade:
      type: object
      required: [name, width, depth, profile, width_variation, variation_period, taper, description]
      properties:
        name:
          type: string
          example: scalpel
        width:
          type: number
          description: Gaping width of the opening at the middle of the cut, m.
        depth:
          type: number
          description: Depth of the cut at its middle, m.
        profile:
          type: string
          enum: [smooth, serrated, irregular]
          description: How the width varies along the cut besides the taper.
        width_variation:
          type: number
          description: Relative amplitude of the width variation (0 for smooth).
        variation_period:
          type: number
          description: Serration pitch or length scale of irregular edges, m.
        taper:
          type: string
          const: spindle
          description: The width tapers to a quarter at the ends.
        description:
          type: string

    Scene:
      type: object
      description: |
        A scene file: every key has a default and unknown keys are an error; GET
        /api/v1/schema lists every key with its type, unit and range, and docs/scene.md
        describes them. The stage sections `skin`, `adsorption`, `hardening`, `surface` switch
        their stage on when present (unless `"enabled": false`); `wounds` is a list, empty or
        absent for no wound stage. Skin meshes are named relative to `--assets` or as
        `uploads/<name>` from POST /api/v1/meshes.
      properties:
        skin:
          type: object
          properties:
            enabled:
              type: boolean
            shape:
              type: string
              enum: [forearm, plane, sphere, box]
            mesh:
              type: string
            size:
              type: array
              items:
                type: number
            transform:
              type: object
              properties:
                translate:
                  $ref: '#/components/schemas/Vec3'
                rotate_deg:
                  $ref: '#/components/schemas/Vec3'
                scale:
                  type: number
        fluid:
          type: object
          properties:
            spacing:
              type: number
            rest_density:
              type: number
            viscosity:
              type: number
            surface_tension:
              type: number
            pressure:
              type: string
              enum: [mcg03, tait, dfsph]
            viscosity_solver:
              type: [string, 'null']
              enum: [explicit, implicit, null]
        blocks:
          type: array
          items:
            type: object
            required: [min, max]
            properties:
              min:
                $ref: '#/components/schemas/Vec3'
              max:
                $ref: '#/components/schemas/Vec3'
              velocity:
                $ref: '#/components/schemas/Vec3'
        adsorption:
          type: object
        hardening:
          type: object
        wounds:
          type: array
          items:
            $ref: '#/components/schemas/Wound'
        gravity:
          $ref: '#/components/schemas/Vec3'
        domain:
          type: object
          properties:
            min:
              oneOf:
                - $ref: '#/components/schemas/Vec3'
                - type: 'null'
            max:
              oneOf:
                - $ref: '#/components/schemas/Vec3'
                - type: 'null'
            boundary:
              type: array
              minItems: 3
              maxItems: 3
              items:
                type: string
                enum: [open, wall, periodic]
        time:
          type: object
          properties:
            duration:
              type: number
            fps:
              type: number
            cfl:
              type: number
            max_dt:
              type: number
        surface:
          type: object
      example:
        skin:
          shape: plane
        wounds:
          - stroke: [[0, 0.001, 0], [0.02, 0, 0]]
            blade: knife
        time:
          duration: 2

    ScenePatch:
      type: object
      description: An RFC 7396 merge patch of the resolved scene (the same keys as `Scene`; `null` removes a key).

    Wound:
      type: object
      description: One wound, as an entry of the scene's `wounds` list.
      required: [stroke]
      properties:
        stroke:
          type: array
          minItems: 2
          items:
            $ref: '#/components/schemas/Vec3'
          description: The cut as drawn, m; each point is projected to the closest point of the skin.
        blade:
          type: string
          default: knife
          description: A blade of GET /api/v1/blades; sets width, depth and profile.
        bleeding:
          type: string
          enum: [capillary, venous, arterial]
          default: venous
        width:
          type: [number, 'null']
          description: Gaping width at the middle of the cut, m; null takes the blade's.
        depth:
          type: [number, 'null']
          description: Depth of the internal model at the middle of the cut, m; null takes the blade's.
        drive:
          type: [number, 'null']
          description: Mean blood-pressure acceleration along the skin normal, m/s^2; null takes the preset's.
        pulsation:
          type: [number, 'null']
          description: Relative amplitude of the cardiac wave, 0 ... 1; null takes the preset's.
        heart_rate:
          type: [number, 'null']
          description: Beats per minute; null takes the preset's.
        start:
          type: number
          default: 0
          description: Simulated time the wound opens, s.
        stop:
          type: [number, 'null']
          description: Simulated time it stops bleeding, s; null never.
        max_projection_distance:
          type: number
          default: 0.005
          description: A stroke point farther than this from the skin is an error, m.

    WoundInfo:
      type: object
      description: A wound as projected onto the skin, with its figures so far.
      required: [index, blade, bleeding, width, depth, length, start, stop, active, path, normals,
                 in_vivo, emitted, bled_volume, rate, model_rate, open_fraction, held_volume]
      properties:
        index:
          type: integer
          description: Position in the session's wound list, from 0.
        blade:
          type: string
        bleeding:
          type: string
        width:
          type: number
          description: m
        depth:
          type: number
          description: m
        length:
          type: number
          description: Length along the skin, m.
        start:
          type: number
          description: s
        stop:
          type: [number, 'null']
          description: s; null when it never stops.
        active:
          type: boolean
          description: Whether it bleeds now.
        path:
          type: array
          items:
            $ref: '#/components/schemas/Vec3'
          description: The projected stroke, resampled along the skin at the particle spacing, m.
        normals:
          type: array
          items:
            $ref: '#/components/schemas/Vec3'
          description: Outward skin normal at each path point.
        in_vivo:
          type: integer
          description: Particles of the wound's internal model.
        emitted:
          type: integer
          description: Particles bled onto the skin so far.
        bled_volume:
          type: number
          description: Volume bled so far, m^3.
        rate:
          type: number
          description: Flow leaving the internal model, m^3/s (smoothed over 0.1 s).
        model_rate:
          type: number
          description: Flow the model's closed form gives for the present drive, m^3/s.
        open_fraction:
          type: number
          description: Mean share of the opening not closed by clotted blood, 0 ... 1.
        held_volume:
          type: number
          description: Volume out of the model waiting at the opening for room on the skin, m^3.

    RunRequest:
      type: object
      description: One of `until` and `steps`; neither runs to the scene's `time.duration`.
      additionalProperties: false
      properties:
        until:
          type: number
          minimum: 0
          maximum: 1000000
          description: Simulated time to run to, s.
        steps:
          type: integer
          minimum: 1
          maximum: 100000000
          description: Time steps to take from now.

    FrameStats:
      type: object
      description: The figures of one frame (the names of stats.jsonl).
      required: [frame, sim_time, wall_time, steps, dt_min, dt_mean, particles, emitted, removed,
                 bled_volume, inside_skin, density_error_mean, density_error_max, triangles, stages]
      properties:
        frame:
          type: integer
          description: Frame number.
        sim_time:
          type: number
          description: Simulated time at the end of the frame, s.
        wall_time:
          type: number
          description: Wall-clock seconds spent stepping the frame.
        frame_wall_time:
          type: number
          description: |
            Wall-clock seconds for the whole frame: stepping, building the blood surface and
            these figures (what real time is measured against).
        steps:
          type: integer
          description: Time steps in the frame.
        dt_min:
          type: number
          description: Smallest time step in the frame, s.
        dt_mean:
          type: number
          description: Mean time step in the frame, s.
        particles:
          type: integer
          description: Fluid particles alive at the end of the frame.
        congealed:
          type: integer
          description: Of the particles, those frozen as scab (hardening.freeze_congealed).
        emitted:
          type: integer
          description: Particles emitted so far (blocks and wounds).
        removed:
          type: integer
          description: Particles removed so far (left the domain).
        bled_volume:
          type: number
          description: Blood emitted by wounds so far, m^3.
        inside_skin:
          type: integer
          description: Particles inside the skin (should be 0).
        density_error_mean:
          type: number
          description: |
            Mean relative density excess, max(rho - rho0, 0) / rho0, over the moving particles
            (frozen scab is a solid the pressure does not act on).
        density_error_max:
          type: number
          description: Largest relative density excess.
        triangles:
          type: integer
          description: Triangles of the blood surface (0 when no surface was built).
        kinetic_energy:
          type: number
          description: J
        energy:
          type: number
          description: Kinetic plus gravitational energy (relative to the origin), J.
        max_speed:
          type: number
          description: m/s
        viscosity_iterations:
          type: integer
          description: Most conjugate-gradient iterations of a step (implicit viscosity).
        pressure_iterations:
          type: integer
          description: Most iterations of a DFSPH solve.
        stages:
          type: object
          description: |
            Wall-clock seconds per stage in the frame, only for stages that exist: neighbors,
            density, pressure, viscosity, surface_tension, adsorption, hardening, wounds,
            integrate, surface.
          additionalProperties:
            type: number
          example:
            neighbors: 0.004
            density: 0.002
            pressure: 0.003
            integrate: 0.001

    SessionSummary:
      type: object
      required: [id, state, sim_time, frame, particles, viewers, created]
      properties:
        id:
          type: string
        state:
          $ref: '#/components/schemas/RunState'
        sim_time:
          type: number
        frame:
          type: integer
        particles:
          type: integer
        viewers:
          type: integer
        created:
          type: string
          format: date-time

    RunState:
      type: string
      enum: [paused, running, failed]
      description: |
        paused: not stepping (new sessions, after a run reached its target, after pause);
        running: stepping frame after frame toward `run`; failed: the simulation stopped on an
        error (`problem` says which) and cannot run again.

    SessionState:
      type: object
      required: [id, created, state, sim_time, frame, steps, particles, run, problem, viewers,
                 stats, wounds, scene]
      properties:
        id:
          type: string
          description: 12 hexadecimal digits.
          example: 3f9a0c5e71b2
        created:
          type: string
          format: date-time
          description: UTC, to the second.
          example: '2025-01-01T12:00:00Z'
        state:
          $ref: '#/components/schemas/RunState'
        sim_time:
          type: number
          description: Simulated time, s.
        frame:
          type: integer
          description: Frames simulated.
        steps:
          type: integer
          description: Time steps taken in all.
        particles:
          type: integer
          description: Fluid particles now.
        run:
          description: The target of the run in progress; null unless running.
          oneOf:
            - type: object
              properties:
                until:
                  type: number
                  description: Simulated time the run stops at, s; absent when only `steps_until` bounds it.
                steps_until:
                  type: integer
                  description: Total step count the run stops at (runs given `steps`).
            - type: 'null'
        problem:
          description: |
            Why the last run stopped early, or null: status 409 when the session exceeded
            `--max-particles` (it is paused), 500 when the simulation failed.
          oneOf:
            - $ref: '#/components/schemas/Problem'
            - type: 'null'
        viewers:
          type: integer
          description: Open streams of the session.
        stats:
          description: The latest frame's figures; null before the first frame.
          oneOf:
            - $ref: '#/components/schemas/FrameStats'
            - type: 'null'
        wounds:
          type: array
          items:
            $ref: '#/components/schemas/WoundInfo'
        scene:
          $ref: '#/components/schemas/Scene'
          description: The resolved scene, every key with its value.

    UploadedMesh:
      type: object
      required: [name, vertices, triangles, bounds]
      properties:
        name:
          type: string
          description: The name scenes give as `skin.mesh`.
          example: uploads/1c291ca3.obj
        vertices:
          type: integer
        triangles:
          type: integer
        bounds:
          type: object
          required: [min, max]
          properties:
            min:
              $ref: '#/components/schemas/Vec3'
            max:
              $ref: '#/components/schemas/Vec3'

    MeshJson:
      type: object
      required: [vertex_count, triangle_count, positions, normals, indices, hardening]
      properties:
        vertex_count:
          type: integer
        triangle_count:
          type: integer
        positions:
          type: array
          items:
            type: number
          description: x, y, z per vertex, flat, m.
        normals:
          type: array
          items:
            type: number
          description: Unit normal x, y, z per vertex, flat.
        indices:
          type: array
          items:
            type: integer
          description: Three vertex indices per triangle, counter-clockwise, flat.
        hardening:
          type: array
          items:
            type: number
          description: Per vertex, 0 fresh ... 1 congealed (0 for the skin).
