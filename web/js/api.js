// The daemon's REST API (JSON under /api/v1) and its Server-Sent Events, as the page uses them.
//
// Every request carries the bearer token kept in localStorage when one is set. A non-2xx answer
// becomes an ApiError holding the server's {"error": {"code", "message", "field"}}. The event
// stream is read with fetch (not EventSource) so that it can carry the Authorization header and
// Last-Event-ID when it reconnects.

import { SaveBlob } from './util.js';

const kBase = 'api/v1';
const kTokenKey = 'needlerl.token';

export class ApiError extends Error {
  constructor(status, code, message, field) {
    super(message);
    this.status = status;
    this.code = code;
    this.field = field || '';
  }
}

export function GetToken() {
  return localStorage.getItem(kTokenKey) || '';
}

export function SetToken(token) {
  if (token) localStorage.setItem(kTokenKey, token);
  else localStorage.removeItem(kTokenKey);
}

// Listeners of the daemon's reachability: each is called with true after any answer, false after
// a request that got none (the banner's "Failed to fetch" goes once the daemon answers again).
const reach_listeners = new Set();
export function OnReachable(listener) {
  reach_listeners.add(listener);
  return () => reach_listeners.delete(listener);
}
function NoteReach(ok) {
  for (const listener of reach_listeners) listener(ok);
}

// fetch(), telling the reachability listeners how it went.
async function Fetch(url, init) {
  let response;
  try {
    response = await fetch(url, init);
  } catch (error) {
    if (error && error.name !== 'AbortError') NoteReach(false);
    throw error;
  }
  NoteReach(true);
  return response;
}

// JSON text of `value`, BigInts written as the exact integers they are (a 64-bit seed beyond
// 2^53 goes out as typed, not as the nearest double).
export function StringifyJson(value, indent) {
  const marked = JSON.stringify(
    value,
    (key, v) => (typeof v === 'bigint' ? `@@bigint:${v}@@` : v),
    indent,
  );
  return marked === undefined ? marked : marked.replace(/"@@bigint:(-?\d+)@@"/g, '$1');
}

function Headers(extra = {}) {
  const headers = { Accept: 'application/json', ...extra };
  const token = GetToken();
  if (token) headers.Authorization = `Bearer ${token}`;
  return headers;
}

// Turns a failed response into an ApiError, whatever its body.
async function ErrorFrom(response) {
  let body = null;
  try {
    body = await response.json();
  } catch {
    // Not JSON: fall through to the status text.
  }
  const error = body && body.error ? body.error : {};
  const message = error.message || `${response.status} ${response.statusText || 'error'}`;
  return new ApiError(
    response.status,
    error.code || `http_${response.status}`,
    message,
    error.field,
  );
}

// One JSON request. `path` is relative to /api/v1; `query` values that are empty are left out.
export async function Request(method, path, { query, body, headers, signal } = {}) {
  let url = `${kBase}${path}`;
  if (query) {
    const params = new URLSearchParams();
    for (const [key, value] of Object.entries(query)) {
      if (value !== undefined && value !== null && value !== '') params.set(key, String(value));
    }
    const text = params.toString();
    if (text) url += `?${text}`;
  }
  const init = { method, headers: Headers(headers), signal };
  if (body !== undefined) {
    init.body = StringifyJson(body);
    init.headers['Content-Type'] = 'application/json';
  }
  const response = await Fetch(url, init);
  if (!response.ok) throw await ErrorFrom(response);
  if (response.status === 204) return null;
  const text = await response.text();
  return text ? ParseJson(text) : null;
}

// JSON.parse, except that integers beyond 2^53 (64-bit episode seeds) come back as their exact
// decimal strings instead of the nearest double. Pure; node tests it.
export function ParseJson(text) {
  return JSON.parse(QuoteBigIntegers(text));
}

// `text` with every integer literal of more than 15 digits outside strings put in quotes.
export function QuoteBigIntegers(text) {
  if (!/\d{16}/.test(text)) return text;
  let out = '';
  let from = 0;
  for (let i = 0; i < text.length; i++) {
    const c = text[i];
    if (c === '"') {
      // Skip the string, escapes included.
      for (i++; i < text.length && text[i] !== '"'; i++) if (text[i] === '\\') i++;
      continue;
    }
    if ((c === '-' || (c >= '0' && c <= '9')) && !/[\w.]/.test(text[i - 1] || '')) {
      const match = /^-?\d+([.eE][-+\d.eE]*)?/.exec(text.slice(i, i + 40));
      if (
        match &&
        !match[1] &&
        match[0].replace('-', '').length > 15 &&
        !Number.isSafeInteger(Number(match[0]))
      ) {
        out += `${text.slice(from, i)}"${match[0]}"`;
        from = i + match[0].length;
      }
      if (match) i += match[0].length - 1;
    }
  }
  return out + text.slice(from);
}

export const Get = (path, options) => Request('GET', path, options);
export const Post = (path, body, options = {}) => Request('POST', path, { ...options, body });
export const Delete = (path, options) => Request('DELETE', path, options);

// Every page of a cursor-paginated list (`next_cursor` beside the array `key`): one body with
// `key` holding all the items, in order. At most `max_pages` requests.
export async function GetAll(path, key, { query = {}, max_pages = 100, ...options } = {}) {
  const first = await Get(path, { ...options, query });
  let body = first;
  const items = Array.isArray(first?.[key]) ? [...first[key]] : [];
  for (let page = 1; body && body.next_cursor && page < max_pages; ++page) {
    body = await Get(path, { ...options, query: { ...query, cursor: body.next_cursor } });
    if (Array.isArray(body?.[key])) items.push(...body[key]);
  }
  if (!first || typeof first !== 'object' || Array.isArray(first)) return first;
  return { ...first, [key]: items, next_cursor: null };
}

// The file name of a Content-Disposition header (filename* or filename), or ''.
export function DispositionFilename(header) {
  if (!header) return '';
  const star = /filename\*\s*=\s*[^']*'[^']*'([^;]+)/i.exec(header);
  if (star) {
    try {
      return decodeURIComponent(star[1].trim());
    } catch {
      // Fall back to the plain parameter.
    }
  }
  const plain = /filename\s*=\s*("((?:[^"\\]|\\.)*)"|[^;\s]+)/i.exec(header);
  if (!plain) return '';
  return plain[2] !== undefined ? plain[2].replace(/\\(.)/g, '$1') : plain[1];
}

// Downloads a binary resource with the token and hands it to the browser as a file, named as
// the server's Content-Disposition says (`fallback` when it says nothing). Returns the name.
export async function Download(path, fallback) {
  const response = await Fetch(`${kBase}${path}`, { headers: Headers({ Accept: '*/*' }) });
  if (!response.ok) throw await ErrorFrom(response);
  const filename = DispositionFilename(response.headers.get('Content-Disposition')) || fallback;
  SaveBlob(await response.blob(), filename);
  return filename;
}

// Parses one SSE block ("event:", "data:", "id:" lines) into {event, data, id}.
function ParseEventBlock(block) {
  const event = { event: 'message', data: '', id: null };
  const data = [];
  for (const line of block.split('\n')) {
    if (!line || line.startsWith(':')) continue;
    const colon = line.indexOf(':');
    const key = colon < 0 ? line : line.slice(0, colon);
    let value = colon < 0 ? '' : line.slice(colon + 1);
    if (value.startsWith(' ')) value = value.slice(1);
    if (key === 'event') event.event = value;
    else if (key === 'data') data.push(value);
    else if (key === 'id') event.id = value;
  }
  event.data = data.join('\n');
  return event;
}

// Reads one connection of `url`'s event stream until it ends, handing each event to on_event
// (type, parsed JSON or raw text, id); `state.last_id` follows the ids. Returns whether any event
// came.
async function ReadStream(url, state, signal, on_event, on_open) {
  const extra = { Accept: 'text/event-stream' };
  if (state.last_id !== null) extra['Last-Event-ID'] = state.last_id;
  const response = await Fetch(url, { headers: Headers(extra), signal });
  if (!response.ok) throw await ErrorFrom(response);
  on_open();
  let received = false;
  const reader = response.body.pipeThrough(new TextDecoderStream()).getReader();
  let buffer = '';
  for (;;) {
    const { value, done } = await reader.read();
    if (done) return received;
    buffer += value.replace(/\r\n?/g, '\n');
    let cut;
    while ((cut = buffer.indexOf('\n\n')) >= 0) {
      const event = ParseEventBlock(buffer.slice(0, cut));
      buffer = buffer.slice(cut + 2);
      if (event.id !== null) state.last_id = event.id;
      if (!event.data) continue;
      received = true;
      on_event(event.event, ParseOrRaw(event.data), event.id);
    }
  }
}

function ParseOrRaw(text) {
  try {
    return ParseJson(text);
  } catch {
    return text;
  }
}

// Follows /jobs/{id}/events until close() is called, reconnecting with Last-Event-ID after a
// dropped connection, with a backoff from 0.5 s to 10 s (at once after a stream that ended
// normally). on_event receives (type, parsed JSON data or raw text, id). `last_id` resumes an
// earlier stream. Returns {close, last_id()}. on_status (optional) receives 'open' (on every
// connection, so the caller can reload what it may have missed) | 'retrying' | 'closed' (with
// the ApiError when the server refused the stream with a 4xx: no point in asking again).
export function FollowEvents(job_id, on_event, on_status = () => {}, { last_id = null } = {}) {
  const controller = new AbortController();
  const state = { last_id, closed: false };
  const url = `${kBase}/jobs/${job_id}/events`;
  (async () => {
    let delay_ms = 500;
    while (!state.closed) {
      try {
        // A stream that ended after sending something is picked up again at once.
        const got = await ReadStream(url, state, controller.signal, on_event, () =>
          on_status('open'),
        );
        if (got) delay_ms = 250;
      } catch (error) {
        if (state.closed) break;
        if (error instanceof ApiError && error.status >= 400 && error.status < 500) {
          state.closed = true;
          on_status('closed', error);
          return;
        }
      }
      if (state.closed) break;
      on_status('retrying');
      await new Promise((resolve) => setTimeout(resolve, delay_ms));
      delay_ms = Math.min(delay_ms * 2, 10000);
    }
  })();
  return {
    close() {
      if (state.closed) return;
      state.closed = true;
      controller.abort();
      on_status('closed');
    },
    last_id: () => state.last_id,
  };
}
