#!/usr/bin/env python3
"""Writes api_spec/openapi.json, the OpenAPI 3.0 form of the REST contract (docs/api.md).

openapi.json is generated: edit this file and run `python3 api_spec/generate_openapi.py`.
Its JobConfig component is converted from job_config.schema.json (draft-07 -> OpenAPI 3.0:
type arrays become nullable, numeric exclusiveMinimum becomes minimum + exclusiveMinimum: true),
so the two never disagree; tests/server/openapi_test.cpp checks that and lints the document.
"""
import copy
import json
import os

HERE = os.path.dirname(os.path.abspath(__file__))
cfg = json.load(open(os.path.join(HERE, 'job_config.schema.json')))
def to_oas(s):
    if isinstance(s, dict):
        out = {}
        for k, v in s.items():
            if k in ('$schema', '$id'): continue
            if k == 'type' and isinstance(v, list):
                t = [x for x in v if x != 'null']; out['type'] = t[0]
                if 'null' in v: out['nullable'] = True
            elif k == 'exclusiveMinimum' and not isinstance(v, bool):
                out['minimum'] = v; out['exclusiveMinimum'] = True
            else:
                out[k] = to_oas(v)
        return out
    if isinstance(s, list): return [to_oas(x) for x in s]
    return s
jobcfg = to_oas(cfg)
ref = lambda n: {'$ref': '#/components/schemas/' + n}
def problem_resp(desc): return {'description': desc, 'content': {'application/problem+json': {'schema': ref('Problem')}}}
def json_resp(desc, schema, headers=None):
    r = {'description': desc, 'content': {'application/json': {'schema': schema}}}
    if headers: r['headers'] = headers
    return r
job_id_param = {'name': 'id', 'in': 'path', 'required': True, 'description': 'job id (j_ and 16 hex digits)',
                'schema': {'type': 'string', 'pattern': '^j_[0-9a-f]{16}$'}}
R = lambda n: {'$ref': '#/components/responses/' + n}
H = lambda n: {'$ref': '#/components/headers/' + n}
doc = {
 'openapi': '3.0.3',
 'info': {'title': 'Saltus', 'version': '1.0.0',
          'description': 'DEM simulations of wind-blown saltation as jobs over REST (docs/api.md). Errors are RFC 9457 problem details; with a token file given to the daemon every path but /healthz and /readyz needs a bearer token.',
          'license': {'name': 'MIT', 'url': 'https://opensource.org/licenses/MIT'},
          'contact': {'name': 'Saltus maintainers'}},
 'servers': [{'url': 'http://127.0.0.1:8080', 'description': 'saltus serve, default port'}],
 'tags': [{'name': 'jobs', 'description': 'submit, watch and fetch simulation jobs'},
          {'name': 'service', 'description': 'health, metrics and the daemon\'s own documents'}],
 'security': [{'bearerAuth': []}, {}],
 'paths': {
  '/v1/jobs': {
   'post': {'operationId': 'submitJob', 'tags': ['jobs'], 'summary': 'Validate and queue a job',
            'description': 'The body is a job config. Honours an Idempotency-Key header (IETF draft): a retry with the same key and body replays the first answer; the same key with another body is 422; a retry while the first is in flight is 409.',
            'parameters': [{'name': 'Idempotency-Key', 'in': 'header', 'required': False, 'description': 'sf-string, e.g. "8e03978e-40d5-43e8-bc93-6894a57f9324"; kept 24 h', 'schema': {'type': 'string', 'maxLength': 257}}],
            'requestBody': {'required': True, 'content': {'application/json': {'schema': ref('JobConfig')}}},
            'responses': {'202': json_resp('queued', ref('Job'), {'Location': H('Location'), 'Retry-After': H('RetryAfter')}),
                          '400': R('BadRequest'), '401': R('Unauthorized'),
                          '409': {**problem_resp('a request with this Idempotency-Key is in flight'), 'headers': {'Retry-After': H('RetryAfter')}},
                          '413': problem_resp('body over max_body_bytes (Content-Length, or the decoded body as it is read)'),
                          '415': problem_resp('a Content-Encoding the daemon does not decode'),
                          '422': problem_resp('invalid config (errors with JSON pointers), over a limit, or an Idempotency-Key reused with another body'),
                          '429': {**problem_resp('queue full (max_queued_jobs)'), 'headers': {'Retry-After': H('RetryAfter')}},
                          '503': R('Unavailable')}},
   'get': {'operationId': 'listJobs', 'tags': ['jobs'], 'summary': 'List jobs, newest first',
           'parameters': [{'name': 'state', 'in': 'query', 'required': False, 'schema': ref('JobState')},
                          {'name': 'scene', 'in': 'query', 'required': False, 'schema': {'type': 'string'}},
                          {'name': 'limit', 'in': 'query', 'required': False, 'schema': {'type': 'integer', 'minimum': 1, 'maximum': 500, 'default': 50}},
                          {'name': 'cursor', 'in': 'query', 'required': False, 'description': 'next_cursor of the previous page (opaque)', 'schema': {'type': 'string'}}],
           'responses': {'200': json_resp('a page of jobs', ref('JobList')), '400': R('BadRequest'), '401': R('Unauthorized')}}},
  '/v1/jobs/{id}': {
   'parameters': [job_id_param],
   'get': {'operationId': 'getJob', 'tags': ['jobs'], 'summary': 'A job\'s status',
           'description': 'Carries a weak ETag; If-None-Match with it answers 304. ?wait=S long-polls up to S seconds for a change.',
           'parameters': [{'name': 'wait', 'in': 'query', 'required': False, 'schema': {'type': 'integer', 'minimum': 0, 'maximum': 30}},
                          {'name': 'If-None-Match', 'in': 'header', 'required': False, 'schema': {'type': 'string'}}],
           'responses': {'200': json_resp('the job', ref('Job'), {'ETag': H('ETag')}), '304': {'description': 'not modified', 'headers': {'ETag': H('ETag')}},
                         '400': R('BadRequest'), '401': R('Unauthorized'), '404': R('NotFound')}},
   'delete': {'operationId': 'deleteJob', 'tags': ['jobs'], 'summary': 'Delete a finished job and its files',
              'responses': {'204': {'description': 'deleted'}, '400': R('BadRequest'), '401': R('Unauthorized'), '403': R('Forbidden'), '404': R('NotFound'),
                            '409': problem_resp('the job has not finished')}}},
  '/v1/jobs/{id}/cancel': {
   'parameters': [job_id_param],
   'post': {'operationId': 'cancelJob', 'tags': ['jobs'], 'summary': 'Cancel a queued or running job',
            'description': 'A queued job is cancelled at once; a running one becomes cancelling (SIGTERM, then SIGKILL after a grace period) and then cancelled; partial results are kept. A finished job is returned unchanged with 200. Takes no body (none, or an empty one). With authentication on, only the token that submitted the job or an admin may cancel it (403 otherwise).',
            'responses': {'202': json_resp('cancel in effect', ref('Job')), '200': json_resp('the job had already finished', ref('Job')),
                          '400': R('BadRequest'), '401': R('Unauthorized'), '403': R('Forbidden'), '404': R('NotFound')}}},
  '/v1/jobs/{id}/summary': {
   'parameters': [job_id_param],
   'get': {'operationId': 'getJobSummary', 'tags': ['jobs'], 'summary': 'The fitted summary of a succeeded job',
           'responses': {'200': json_resp('the summary', ref('Summary')), '400': R('BadRequest'), '401': R('Unauthorized'), '404': R('NotFound'),
                         '409': problem_resp('the job has not succeeded')}}},
  '/v1/jobs/{id}/result.h5': {
   'parameters': [job_id_param],
   'get': {'operationId': 'getJobResult', 'tags': ['jobs'], 'summary': 'The HDF5 (H5MD 1.1) result, once finalized',
           'parameters': [{'name': 'Range', 'in': 'header', 'required': False, 'description': 'one byte range: bytes=a-b, a- or -n', 'schema': {'type': 'string'}},
                          {'name': 'If-Range', 'in': 'header', 'required': False, 'schema': {'type': 'string'}},
                          {'name': 'If-None-Match', 'in': 'header', 'required': False, 'schema': {'type': 'string'}}],
           'responses': {'200': {'description': 'the file', 'headers': {'ETag': H('ETag'), 'Accept-Ranges': H('AcceptRanges')}, 'content': {'application/x-hdf5': {'schema': {'type': 'string', 'format': 'binary'}}}},
                         '206': {'description': 'a byte range of the file', 'headers': {'ETag': H('ETag'), 'Accept-Ranges': H('AcceptRanges'), 'Content-Range': H('ContentRange')}, 'content': {'application/x-hdf5': {'schema': {'type': 'string', 'format': 'binary'}}}},
                         '304': {'description': 'not modified'},
                         '400': R('BadRequest'), '401': R('Unauthorized'), '404': R('NotFound'),
                         '409': problem_resp('the job has not finished or its result was never finalized'),
                         '416': {'description': 'range outside the file', 'headers': {'Content-Range': H('ContentRange')}, 'content': {'application/problem+json': {'schema': ref('Problem')}}}}}},
  '/v1/jobs/{id}/result.xmf': {
   'parameters': [job_id_param],
   'get': {'operationId': 'getJobXdmf', 'tags': ['jobs'], 'summary': 'The XDMF sidecar of the result (ParaView)',
           'responses': {'200': {'description': 'the file', 'headers': {'ETag': H('ETag')}, 'content': {'application/xml': {'schema': {'type': 'string'}}}},
                         '206': {'description': 'a byte range of the file', 'content': {'application/xml': {'schema': {'type': 'string'}}}},
                         '304': {'description': 'not modified'},
                         '400': R('BadRequest'), '401': R('Unauthorized'), '404': R('NotFound'), '409': problem_resp('the job has not finished')}}},
  '/v1/jobs/{id}/log': {
   'parameters': [job_id_param],
   'get': {'operationId': 'getJobLog', 'tags': ['jobs'], 'summary': 'The job\'s log (the run\'s stderr and the daemon\'s notes)',
           'responses': {'200': {'description': 'the log', 'content': {'text/plain': {'schema': {'type': 'string'}}}},
                         '206': {'description': 'a byte range of the log', 'content': {'text/plain': {'schema': {'type': 'string'}}}},
                         '400': R('BadRequest'), '401': R('Unauthorized'), '404': R('NotFound')}}},
  '/v1/scenes': {'get': {'operationId': 'listScenes', 'tags': ['service'], 'summary': 'Scenes with their defaults',
                         'responses': {'200': json_resp('the scenes', ref('SceneList')), '401': R('Unauthorized')}}},
  '/v1/limits': {'get': {'operationId': 'getLimits', 'tags': ['service'], 'summary': 'The daemon\'s limits',
                         'responses': {'200': json_resp('the limits', ref('Limits')), '401': R('Unauthorized')}}},
  '/v1/openapi.json': {'get': {'operationId': 'getOpenApi', 'tags': ['service'], 'summary': 'This document',
                               'responses': {'200': json_resp('OpenAPI 3.0 document', {'type': 'object'}), '401': R('Unauthorized')}}},
  '/v1/job_config.schema.json': {'get': {'operationId': 'getJobConfigSchema', 'tags': ['service'], 'summary': 'The job-config JSON Schema (draft-07)',
                               'responses': {'200': {'description': 'JSON Schema', 'content': {'application/schema+json': {'schema': {'type': 'object'}}}}, '401': R('Unauthorized')}}},
  '/healthz': {'get': {'operationId': 'getHealth', 'tags': ['service'], 'summary': 'Liveness', 'security': [],
                       'responses': {'200': json_resp('the process answers', ref('Health'))}}},
  '/readyz': {'get': {'operationId': 'getReadiness', 'tags': ['service'], 'summary': 'Readiness: store writable, disk free, accepting jobs', 'security': [],
                      'responses': {'200': json_resp('ready', ref('Readiness')), '503': json_resp('not ready', ref('Readiness'))}}},
  '/metrics': {'get': {'operationId': 'getMetrics', 'tags': ['service'], 'summary': 'Prometheus text format: jobs by state, queue depth, particle-steps/s, HTTP requests',
                       'responses': {'200': {'description': 'metrics', 'content': {'text/plain': {'schema': {'type': 'string'}}}}, '401': R('Unauthorized')}}},
 },
 'components': {
  'securitySchemes': {'bearerAuth': {'type': 'http', 'scheme': 'bearer', 'description': 'a token of the daemon\'s --token-file'}},
  'headers': {
    'ETag': {'description': 'weak for job status, strong for files', 'schema': {'type': 'string'}},
    'Location': {'description': 'the new job', 'schema': {'type': 'string'}},
    'RetryAfter': {'description': 'seconds before polling or retrying', 'schema': {'type': 'integer'}},
    'AcceptRanges': {'description': 'bytes', 'schema': {'type': 'string'}},
    'ContentRange': {'description': 'bytes a-b/size, or bytes */size with 416', 'schema': {'type': 'string'}}},
  'responses': {
    'BadRequest': problem_resp('malformed request (body not JSON, bad parameter, invalid id)'),
    'Unauthorized': problem_resp('authentication on and no valid bearer token'),
    'Forbidden': problem_resp('the job belongs to another token; its owner or an admin may change it (docs/operations.md)'),
    'NotFound': problem_resp('no such job'),
    'Unavailable': problem_resp('the job store is not available'),
    'HeadTooLarge': problem_resp('the request head is over 64 KiB or 100 header lines (docs/operations.md, "Limits and security")')},
  'schemas': {
    'JobState': {'type': 'string', 'enum': ['queued', 'running', 'cancelling', 'succeeded', 'failed', 'cancelled']},
    'Job': {'type': 'object',
            'required': ['id', 'name', 'scene', 'state', 'progress', 'simulated_time', 'created_at', 'started_at', 'finished_at', 'eta_seconds', 'error', 'config', 'links'],
            'properties': {
              'id': {'type': 'string', 'pattern': '^j_[0-9a-f]{16}$'},
              'name': {'type': 'string'},
              'scene': {'type': 'string', 'enum': ['collision', 'settling', 'bed', 'splash', 'saltation', 'splash_calibration']},
              'state': ref('JobState'),
              'progress': {'type': 'number', 'minimum': 0, 'maximum': 1},
              'simulated_time': {'type': 'number', 'minimum': 0, 'description': 's'},
              'step': {'type': 'integer', 'minimum': 0},
              'created_at': {'type': 'string', 'format': 'date-time'},
              'started_at': {'type': 'string', 'format': 'date-time', 'nullable': True},
              'finished_at': {'type': 'string', 'format': 'date-time', 'nullable': True},
              'eta_seconds': {'type': 'number', 'nullable': True},
              'attempt': {'type': 'integer', 'minimum': 0, 'description': 'child processes started so far (a daemon restart adds one)'},
              'error': {'type': 'object', 'nullable': True, 'required': ['code', 'message'],
                        'properties': {'code': {'type': 'string', 'description': 'simulation_failed, invalid_config, crashed, cancelled, daemon_restart, missing_result, interrupted, worker_error'},
                                       'message': {'type': 'string'}}},
              'config': ref('JobConfig'),
              'links': {'type': 'object', 'required': ['self', 'summary', 'result', 'log'],
                        'properties': {k: {'type': 'string'} for k in ['self', 'summary', 'result', 'log']}}}},
    'JobList': {'type': 'object', 'required': ['jobs', 'next_cursor'],
                'properties': {'jobs': {'type': 'array', 'items': ref('Job')}, 'next_cursor': {'type': 'string', 'nullable': True}}},
    'JobConfig': jobcfg,
    'Summary': {'type': 'object', 'required': ['job_id', 'scene'], 'additionalProperties': True,
                'description': 'docs/api.md "Summary": always job_id, scene, saltus_version, wall_seconds, steps, time_step, particles, particle_steps_per_second, fragmentation_number; more per scene',
                'properties': {'job_id': {'type': 'string'}, 'scene': {'type': 'string'}, 'saltus_version': {'type': 'string'},
                               'wall_seconds': {'type': 'number'}, 'steps': {'type': 'integer'}, 'time_step': {'type': 'number'},
                               'particles': {'type': 'integer'}, 'particle_steps_per_second': {'type': 'number'},
                               'fragmentation_number': {'type': 'number', 'nullable': True},
                               'bed_from_cache': {'type': 'boolean', 'description': 'bed, splash, saltation: the settled bed was restored from the bed cache (saltus run --bed-cache; the daemon keeps one in <data>/bed-cache) instead of being deposited and settled'},
                               'bed_cache_key': {'type': 'string', 'pattern': '^[0-9a-f]{64}$', 'description': 'bed, splash, saltation: SHA-256 of everything that determines the settled bed (solver/scenes/bed_cache.hpp); jobs with the same key share one bed'},
                               'impact_statistics': {'type': 'object', 'description': 'saltation, both bed models: what the bed does with the saltating grains that strike it, over the saturated window (solver/splash/impact_statistics.hpp): impacts, impacts_per_area_second, rebound_fraction, mean_impact_speed, mean_impact_angle_deg, mean_rebound_ratio, mean_rebound_angle_deg, ejections, ejections_per_impact, mean_rebound_streamwise_ratio (V_r,x / V_i, signed: how much of the rebound goes downwind), mean_ejection_speed, mean_ejection_angle_deg, mean_ejection_streamwise_speed (V_x at lift-off, signed), airborne_collisions (touches of saltating grains above h + <d>, not impacts), window {from, to}, by_impact_speed [{speed_min, speed_max, impacts, rebound_fraction, mean_impact_speed, mean_impact_angle_deg, mean_rebound_ratio, mean_rebound_angle_deg, mean_rebound_streamwise_ratio}]; means of empty sets are null',
                                                     'required': ['impacts', 'rebound_fraction', 'ejections', 'by_impact_speed', 'window'],
                                                     'properties': {'impacts': {'type': 'integer'}, 'ejections': {'type': 'integer'},
                                                                    'rebound_fraction': {'type': 'number', 'nullable': True},
                                                                    'by_impact_speed': {'type': 'array', 'items': {'type': 'object'}},
                                                                    'window': {'type': 'object', 'properties': {'from': {'type': 'number'}, 'to': {'type': 'number'}}}}}}},
    'SceneList': {'type': 'object', 'required': ['scenes'],
                  'properties': {'scenes': {'type': 'array', 'items': {'type': 'object', 'required': ['name', 'defaults'],
                                  'properties': {'name': {'type': 'string'}, 'defaults': ref('JobConfig')}}}}},
    'Limits': {'type': 'object', 'required': ['max_particles', 'max_particle_steps', 'max_body_bytes', 'max_queued_jobs', 'max_wait_seconds'],
               'properties': {'max_particles': {'type': 'integer'}, 'max_particle_steps': {'type': 'number'}, 'max_body_bytes': {'type': 'integer'},
                              'max_queued_jobs': {'type': 'integer'}, 'max_wait_seconds': {'type': 'integer'}}},
    'Health': {'type': 'object', 'required': ['status'], 'properties': {'status': {'type': 'string', 'enum': ['ok']}}},
    'Readiness': {'type': 'object', 'required': ['status', 'checks'],
                  'properties': {'status': {'type': 'string', 'enum': ['ready', 'not_ready']},
                                 'checks': {'type': 'object', 'properties': {'store': {'type': 'boolean'}, 'disk': {'type': 'boolean'}, 'accepting': {'type': 'boolean'}}}}},
    'Problem': {'type': 'object', 'required': ['type', 'title', 'status'], 'description': 'RFC 9457 problem details',
                'properties': {'type': {'type': 'string'}, 'title': {'type': 'string'}, 'status': {'type': 'integer', 'minimum': 400, 'maximum': 599},
                               'detail': {'type': 'string'}, 'instance': {'type': 'string'},
                               'errors': {'type': 'array', 'items': {'type': 'object', 'required': ['path', 'message'],
                                          'properties': {'path': {'type': 'string', 'description': 'JSON pointer into the submitted document'}, 'message': {'type': 'string'}}}},
                               'limit': {'type': 'object', 'required': ['name', 'value'], 'properties': {'name': {'type': 'string'}, 'value': {'type': 'number'}, 'requested': {'type': 'number'}}},
                               'state': ref('JobState')}}}}}
# ---- Sweeps (docs/sweeps.md): one request runs a grid of jobs.
sweep_id_param = {'name': 'id', 'in': 'path', 'required': True, 'description': 'sweep id (s_ and 16 hex digits)',
                  'schema': {'type': 'string', 'pattern': '^s_[0-9a-f]{16}$'}}
sweep_state = {'type': 'string', 'enum': ['queued', 'running', 'cancelling', 'succeeded', 'failed', 'cancelled'],
               'description': 'derived from the children: queued until one starts, running, cancelling after a cancel until every child ended; then cancelled (a cancel), failed (a child failed or was deleted), cancelled (a child was cancelled) or succeeded'}
cell = {'type': 'object', 'required': ['mean', 'stderr', 'count'],
        'properties': {'mean': {'type': 'number', 'nullable': True}, 'stderr': {'type': 'number', 'nullable': True, 'description': 's / sqrt(n); null for n < 2'},
                       'count': {'type': 'integer', 'minimum': 0}}}
doc['tags'].insert(1, {'name': 'sweeps', 'description': 'grids of jobs over config axes, and their aggregate tables'})
doc['paths'].update({
  '/v1/sweeps': {
   'post': {'operationId': 'submitSweep', 'tags': ['sweeps'], 'summary': 'Validate and queue a grid of jobs',
            'description': 'The body is a base job config plus axes (dotted config paths, each with a list of values), their Cartesian product or, with zip, their pairs, and seeds replicates per point. Every child config is validated before any child is queued; a bad point answers 422 naming the point and the field. Honours an Idempotency-Key as POST /v1/jobs does.',
            'parameters': [{'name': 'Idempotency-Key', 'in': 'header', 'required': False, 'description': 'sf-string; kept 24 h', 'schema': {'type': 'string', 'maxLength': 257}}],
            'requestBody': {'required': True, 'content': {'application/json': {'schema': ref('SweepRequest')}}},
            'responses': {'202': json_resp('queued', ref('Sweep'), {'Location': H('Location'), 'Retry-After': H('RetryAfter')}),
                          '400': R('BadRequest'), '401': R('Unauthorized'),
                          '409': {**problem_resp('a request with this Idempotency-Key is in flight'), 'headers': {'Retry-After': H('RetryAfter')}},
                          '413': problem_resp('body over max_body_bytes'),
                          '422': problem_resp('a point is invalid (errors name the point and the field), the sweep is over a limit, or an Idempotency-Key was reused with another body'),
                          '429': {**problem_resp('the children would overfill the queue (max_queued_jobs)'), 'headers': {'Retry-After': H('RetryAfter')}},
                          '503': R('Unavailable')}},
   'get': {'operationId': 'listSweeps', 'tags': ['sweeps'], 'summary': 'List sweeps, newest first',
           'parameters': [{'name': 'limit', 'in': 'query', 'required': False, 'schema': {'type': 'integer', 'minimum': 1, 'maximum': 500, 'default': 50}},
                          {'name': 'cursor', 'in': 'query', 'required': False, 'description': 'next_cursor of the previous page (opaque)', 'schema': {'type': 'string'}}],
           'responses': {'200': json_resp('a page of sweeps', ref('SweepList')), '400': R('BadRequest'), '401': R('Unauthorized')}}},
  '/v1/sweeps/{id}': {
   'parameters': [sweep_id_param],
   'get': {'operationId': 'getSweep', 'tags': ['sweeps'], 'summary': 'A sweep\'s state, progress and children',
           'parameters': [{'name': 'wait', 'in': 'query', 'required': False, 'description': 'long-poll up to this many seconds for a change', 'schema': {'type': 'integer', 'minimum': 0, 'maximum': 30}}],
           'responses': {'200': json_resp('the sweep', ref('Sweep')), '400': R('BadRequest'), '401': R('Unauthorized'), '404': R('NotFound')}},
   'delete': {'operationId': 'deleteSweep', 'tags': ['sweeps'], 'summary': 'Delete a finished sweep with its children and their files',
              'responses': {'204': {'description': 'deleted'}, '400': R('BadRequest'), '401': R('Unauthorized'), '404': R('NotFound'),
                            '409': problem_resp('a child has not ended')}}},
  '/v1/sweeps/{id}/cancel': {
   'parameters': [sweep_id_param],
   'post': {'operationId': 'cancelSweep', 'tags': ['sweeps'], 'summary': 'Cancel every child that has not ended',
            'responses': {'202': json_resp('cancel in effect', ref('Sweep')), '200': json_resp('every child had already ended: unchanged', ref('Sweep')), '400': R('BadRequest'), '401': R('Unauthorized'), '404': R('NotFound')}}},
  '/v1/sweeps/{id}/table': {
   'parameters': [sweep_id_param],
   'get': {'operationId': 'getSweepTable', 'tags': ['sweeps'], 'summary': 'The aggregate: one row per point, series for figures, trends over each axis',
           'description': 'JSON by default; CSV (one row per point: point, the axes, succeeded, expected, then <key>.mean, <key>.stderr, <key>.count) under Accept: text/csv. A partial sweep aggregates what has succeeded and says so (complete false).',
           'responses': {'200': {'description': 'the table', 'content': {'application/json': {'schema': ref('SweepTable')}, 'text/csv': {'schema': {'type': 'string'}}}},
                         '400': R('BadRequest'), '401': R('Unauthorized'), '404': R('NotFound')}}},
})
doc['components']['schemas'].update({
  'SweepRequest': {'type': 'object', 'required': ['base', 'axes'], 'additionalProperties': False,
                   'properties': {'base': ref('JobConfig'),
                                  'axes': {'type': 'object', 'minProperties': 1, 'description': 'dotted path into the job config -> its values, e.g. {"material.cohesion": [0, 1e-6]}',
                                           'additionalProperties': {'type': 'array', 'minItems': 1, 'items': {}}},
                                  'zip': {'type': 'boolean', 'default': False, 'description': 'pair the axes (i-th values together) instead of their Cartesian product'},
                                  'seeds': {'type': 'integer', 'minimum': 1, 'maximum': 1000, 'default': 1, 'description': 'replicates per point, seeds s0 .. s0+seeds-1'},
                                  'name': {'type': 'string'}}},
  'SweepState': sweep_state,
  'Sweep': {'type': 'object',
            'required': ['id', 'name', 'scene', 'state', 'progress', 'eta_seconds', 'created_at', 'backend', 'axes', 'zip', 'seeds', 'points', 'counts', 'children', 'links'],
            'properties': {
              'id': {'type': 'string', 'pattern': '^s_[0-9a-f]{16}$'},
              'name': {'type': 'string'}, 'scene': {'type': 'string'},
              'state': ref('SweepState'),
              'progress': {'type': 'number', 'minimum': 0, 'maximum': 1, 'description': 'mean of the children\'s progress'},
              'eta_seconds': {'type': 'number', 'nullable': True, 'description': 'time since the first child started, scaled by the progress left; null before any progress'},
              'created_at': {'type': 'string', 'format': 'date-time'},
              'backend': {'type': 'string', 'enum': ['local', 'slurm'], 'description': 'what runs the children: local (the worker pool) or slurm (saltus serve --backend slurm)'},
              'axes': {'type': 'object', 'additionalProperties': {'type': 'array', 'items': {}}},
              'zip': {'type': 'boolean'}, 'seeds': {'type': 'integer', 'minimum': 1},
              'points': {'type': 'array', 'items': {'type': 'object', 'description': 'axis -> value'}},
              'counts': {'type': 'object', 'description': 'children by state; missing = deleted through DELETE /v1/jobs/{id}',
                         'additionalProperties': {'type': 'integer', 'minimum': 0}},
              'children': {'type': 'array', 'items': {'type': 'object', 'required': ['point', 'replicate', 'id', 'state'],
                                                      'properties': {'point': {'type': 'integer', 'minimum': 0}, 'replicate': {'type': 'integer', 'minimum': 0},
                                                                     'id': {'type': 'string', 'pattern': '^j_[0-9a-f]{16}$'},
                                                                     'state': {'type': 'string', 'enum': ['queued', 'running', 'cancelling', 'succeeded', 'failed', 'cancelled', 'missing']}}}},
              'links': {'type': 'object', 'required': ['self', 'table', 'cancel'],
                        'properties': {k: {'type': 'string'} for k in ['self', 'table', 'cancel']}}}},
  'SweepList': {'type': 'object', 'required': ['sweeps', 'next_cursor'],
                'properties': {'sweeps': {'type': 'array', 'items': ref('Sweep')}, 'next_cursor': {'type': 'string', 'nullable': True}}},
  'SweepTable': {'type': 'object', 'required': ['sweep_id', 'scene', 'state', 'complete', 'axes', 'keys', 'rows', 'trends', 'counts'],
                 'properties': {
                   'sweep_id': {'type': 'string', 'pattern': '^s_[0-9a-f]{16}$'}, 'scene': {'type': 'string'},
                   'state': ref('SweepState'),
                   'complete': {'type': 'boolean', 'description': 'false while a child has not succeeded: rows aggregate the replicates that have'},
                   'note': {'type': 'string'},
                   'counts': {'type': 'object', 'additionalProperties': {'type': 'integer'}},
                   'axes': {'type': 'array', 'items': {'type': 'string'}},
                   'keys': {'type': 'array', 'items': {'type': 'string'}, 'description': 'numeric summary keys, nested ones joined with a dot (splashed_count.mean, threshold_ratio.shao_lu)'},
                   'rows': {'type': 'array', 'items': {'type': 'object', 'required': ['point', 'axes', 'succeeded', 'expected', 'values', 'series'],
                            'properties': {'point': {'type': 'integer', 'minimum': 0},
                                           'axes': {'type': 'object', 'description': "the point's axis values; an axis that another key of its config overrides (wind.shear_velocity under a wind.schedule) shows that key's value"},
                                           'overridden': {'type': 'object', 'description': 'only when the point overrides an axis: per such axis, the value asked for and the key that overrides it',
                                                          'additionalProperties': {'type': 'object', 'required': ['value', 'by'],
                                                                                   'properties': {'value': {}, 'by': {'type': 'string'}}}},
                                           'succeeded': {'type': 'integer', 'minimum': 0}, 'expected': {'type': 'integer', 'minimum': 1},
                                           'values': {'type': 'object', 'additionalProperties': cell},
                                           'series': {'type': 'object', 'description': 'splash: splash_speed_histogram {edges, counts} summed over replicates; saltation: one entry per replicate with time, surface_shear_velocity, mass_flux, transport_distance, fit_mass_flux (eq. 6) and fit {saturated_mass_flux, saturation_length, x0}',
                                                      'properties': {'splash_speed_histogram': {'type': 'object', 'properties': {'edges': {'type': 'array', 'items': {'type': 'number'}}, 'counts': {'type': 'array', 'items': {'type': 'number'}}}},
                                                                     'saltation': {'type': 'array', 'items': {'type': 'object'}}}}}}},
                   'trends': {'type': 'array', 'items': {'type': 'object', 'required': ['axis', 'key', 'fixed', 'n', 'spearman_rho', 'spearman_p', 'power_law'],
                              'properties': {'axis': {'type': 'string'}, 'key': {'type': 'string'},
                                             'fixed': {'type': 'object', 'description': 'the other axes\' values of this series'},
                                             'n': {'type': 'integer', 'minimum': 3},
                                             'spearman_rho': {'type': 'number', 'nullable': True}, 'spearman_p': {'type': 'number', 'nullable': True},
                                             'power_law': {'type': 'object', 'nullable': True, 'required': ['exponent', 'prefactor', 'r_squared', 'n'],
                                                           'properties': {'exponent': {'type': 'number'}, 'prefactor': {'type': 'number'}, 'r_squared': {'type': 'number'}, 'n': {'type': 'integer'}}}}}}}},
})
doc['components']['schemas']['Limits']['properties'].update({'max_sweep_points': {'type': 'integer'}, 'max_sweep_particle_steps': {'type': 'number'}})
doc['components']['schemas']['Problem']['properties']['errors']['items']['properties'].update({
  'point': {'type': 'integer', 'minimum': 0, 'description': 'sweeps: the index of the point at fault'},
  'values': {'type': 'object', 'description': 'sweeps: the axis values of that point'},
  'config_path': {'type': 'string', 'description': 'sweeps: JSON pointer into the point\'s job config'}})


# One example per media type of every operation (spectral's oas3-valid-media-example checks
# each against its schema).
EX_JOB = {'id': 'j_4f1c2a9b0d3e5f67', 'name': 'collision', 'scene': 'collision', 'state': 'succeeded',
          'progress': 1.0, 'simulated_time': 0.001, 'step': 100, 'created_at': '2026-01-05T10:00:00.000Z',
          'started_at': '2026-01-05T10:00:00.120Z', 'finished_at': '2026-01-05T10:00:01.470Z',
          'eta_seconds': 0, 'attempt': 1, 'error': None, 'config': {'scene': 'collision'},
          'links': {'self': '/v1/jobs/j_4f1c2a9b0d3e5f67', 'summary': '/v1/jobs/j_4f1c2a9b0d3e5f67/summary',
                    'result': '/v1/jobs/j_4f1c2a9b0d3e5f67/result.h5', 'log': '/v1/jobs/j_4f1c2a9b0d3e5f67/log'}}
EX_QUEUED = {**EX_JOB, 'state': 'queued', 'progress': 0, 'simulated_time': 0, 'step': 0, 'started_at': None,
             'finished_at': None, 'eta_seconds': None, 'attempt': 0}
EXAMPLES = {
  'Job': EX_JOB,
  'JobList': {'jobs': [EX_JOB], 'next_cursor': None},
  'Summary': {'job_id': 'j_4f1c2a9b0d3e5f67', 'scene': 'collision', 'saltus_version': '1.0.0', 'wall_seconds': 1.35,
              'steps': 100, 'time_step': 1e-05, 'particles': 2, 'particle_steps_per_second': 148.1,
              'fragmentation_number': None},
  'SceneList': {'scenes': [{'name': 'collision', 'defaults': {'scene': 'collision'}}]},
  'Limits': {'max_particles': 2000000, 'max_particle_steps': 1e13, 'max_body_bytes': 1048576,
             'max_queued_jobs': 1000, 'max_wait_seconds': 30},
  'Health': {'status': 'ok'},
  'Readiness': {'status': 'ready', 'checks': {'store': True, 'disk': True, 'accepting': True}},
  'Problem': {'type': 'urn:saltus:problem:invalid-config', 'title': 'Invalid job config', 'status': 422,
              'detail': '1 field(s) of the config are invalid',
              'errors': [{'path': '/material/cohesion', 'message': 'the number is outside the range of a double (about 1.8e308)'}]},
}
TEXT_EXAMPLES = {
  'text/plain': 'saltus_queue_depth 0\n',
  'application/xml': '<?xml version="1.0"?><Xdmf Version="2.0"/>',
  'application/x-hdf5': 'HDF5 bytes',
}
def example_for(schema, media):
    name = schema.get('$ref', '').rsplit('/', 1)[-1]
    if name in EXAMPLES: return EXAMPLES[name]
    if media in TEXT_EXAMPLES and schema.get('type') == 'string': return TEXT_EXAMPLES[media]
    if media in ('application/json', 'application/schema+json') and schema.get('type') == 'object':
        return {'openapi': '3.0.3'} if media == 'application/json' else {'type': 'object'}
    return None
def add_examples(responses):
    for r in responses.values():
        for media, body in r.get('content', {}).items():
            if 'example' in body or 'examples' in body: continue
            ex = example_for(body.get('schema', {}), media)
            if ex is not None: body['example'] = ex
for path, item in doc['paths'].items():
    for method, op in item.items():
        if method == 'parameters': continue
        add_examples(op['responses'])
        for media, body in op.get('requestBody', {}).get('content', {}).items():
            body.setdefault('example', {'scene': 'collision', 'name': 'collision'})
doc['paths']['/v1/jobs']['post']['responses']['202']['content']['application/json']['example'] = EX_QUEUED
doc['paths']['/v1/sweeps']['post']['requestBody']['content']['application/json']['example'] = {
    'base': {'scene': 'collision'}, 'axes': {'collision.speed': [0.5, 1.0]}, 'seeds': 1}
add_examples(doc['components']['responses'])

DESCRIPTIONS = {
  'listJobs': 'Newest first, `limit` per page (default 50); `next_cursor` is null on the last page. Filters by state and scene.',
  'deleteJob': 'Removes a succeeded, failed or cancelled job and its folder. With authentication on, only the token that submitted the job or an admin may delete it (403 otherwise).',
  'getJobSummary': 'The summary.json of a succeeded job (docs/api.md, "Summary") with its job_id.',
  'getJobResult': 'The finalized result file. Supports one byte range (Range, If-Range) for resuming; an invalid Range header is ignored (RFC 9110 §14.2) and the whole file is sent.',
  'getJobXdmf': 'The XDMF-2 sidecar that lets ParaView open result.h5.',
  'getJobLog': 'The run\'s stderr and the daemon\'s notes, as text.',
  'listScenes': 'Every scene with the full config its defaults make.',
  'getLimits': 'The limits a submitted job is checked against.',
  'getOpenApi': 'The OpenAPI document the daemon was built with.',
  'getJobConfigSchema': 'The draft-07 JSON Schema that job configs are validated with.',
  'getHealth': 'Answers 200 while the process serves HTTP; needs no token.',
  'getReadiness': 'Answers 200 when the store is writable, the disk has room and the daemon accepts jobs; 503 otherwise. Needs no token.',
  'getMetrics': 'Prometheus text format 0.0.4; the names are listed in docs/operations.md.',
  'listSweeps': 'Newest first, `limit` per page (default 50); `next_cursor` is null on the last page.',
  'getSweep': 'State derived from the children, progress, ETA and the children with their points (docs/sweeps.md).',
  'deleteSweep': 'Removes an ended sweep, its children and their folders; 409 while a child is still queued or running.',
  'cancelSweep': 'Cancels every child still queued or running; a sweep that has ended is answered as it is.',
  'getSweepTable': 'One row per point (axis values, then mean, standard error and count of every numeric summary key), per-point series and the trends over each axis; JSON, or CSV under Accept: text/csv. A partial sweep aggregates what has finished and says so.',
}
for path, item in doc['paths'].items():
    for method, op in item.items():
        if method == 'parameters': continue
        if not op.get('description'): op['description'] = DESCRIPTIONS[op['operationId']]
        # The connection guard answers any request whose head is too large.
        op['responses'].setdefault('431', R('HeadTooLarge'))

# Sweeps are owned as jobs are: another token's cancel or delete is refused.
doc['paths']['/v1/sweeps/{id}']['delete']['responses']['403'] = R('Forbidden')
doc['paths']['/v1/sweeps/{id}/cancel']['post']['responses']['403'] = R('Forbidden')

# ---- Faults (docs/operations.md): a short disk, partial results, stalled runs.
doc['paths']['/v1/jobs']['post']['responses']['507'] = {
    **problem_resp('the data folder is short of disk space (below saltus serve --min-free-mb); nothing was stored'),
    'headers': {'Retry-After': H('RetryAfter')}}
result_get = doc['paths']['/v1/jobs/{id}/result.h5']['get']['responses']
result_get['200']['description'] = ('the file: the finalized result, or for a job that ended before finalizing '
                                    '(cancelled, failed) the partial one, marked by Saltus-Result-Partial: true')
result_get['200'].setdefault('headers', {})['Saltus-Result-Partial'] = {
    'description': 'true when the file is the partial result of a run that did not finalize',
    'schema': {'type': 'string', 'enum': ['true']}}
if '409' in result_get:
    result_get['409']['description'] = 'the job has not finished (the result is still being written)'
job_schema = doc['components']['schemas']['Job']['properties']
job_schema['error']['properties']['code']['description'] += (
    ', stalled (no progress heartbeat for saltus serve --stall-timeout), no_space (the data folder ran out of disk space)')
job_schema['result_partial'] = {
    'type': 'boolean',
    'description': 'in the status of one ended job (GET /v1/jobs/{id}): true when the run ended before finalizing its '
                   'result, so that GET result.h5 serves the partial file (header Saltus-Result-Partial: true)'}

# ---- Listing views: view=basic leaves out each job's config (AIP-157 partial views).
doc['paths']['/v1/jobs']['get']['parameters'].append(
    {'name': 'view', 'in': 'query', 'required': False,
     'description': "full: each job as GET /v1/jobs/{id} answers it; basic: without its config, "
                    "which may embed a calibration table of megabytes",
     'schema': {'type': 'string', 'enum': ['full', 'basic'], 'default': 'full'}})
listed = copy.deepcopy(doc['components']['schemas']['Job'])
listed['required'] = [k for k in listed['required'] if k != 'config']
listed['description'] = 'a job of a list page: the job object, without config under view=basic'
doc['components']['schemas']['JobInList'] = listed
doc['components']['schemas']['JobList']['properties']['jobs']['items'] = ref('JobInList')

with open(os.path.join(HERE, 'openapi.json'), 'w') as out:
    json.dump(doc, out, indent=2)
    out.write('\n')
