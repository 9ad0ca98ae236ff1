// The rating page: sign in by link, rate each item's two motions (blind: "A" and "B"),
// submit; progress, resume, keyboard shortcuts, and an outbox in localStorage so a rating
// made while the server is unreachable is kept and retried, never lost silently.
import { Camera } from "./camera.js";
import { decodeBody, decodeMotion, decodePrimitives } from "./codec.js";
import { choice, fields, missingFields, renderForm, saveDraft, stepValue } from "./form.js";
import { Stage } from "./gl.js";
import { takeLinkToken } from "./signin.js";
import { $, ApiError, DRAFT_KEY, OUTBOX_KEY, S, SIDE_NAME, SPEEDS, TOKEN_KEY, VIEWPOINTS, api, refusedForGood } from "./state.js";

window.motionscope = S;  // for the browser test and the curious
S.onConnection = (ok) => setOnline(ok);
/** The page's pixels now (drawn in this task, so the canvas still holds them), and where each
 * view is on it (CSS pixels): for the browser test. */
S.snapshot = ({ ground = true } = {}) => {
  drawAll({ ground });
  const url = S.stage.canvas.toDataURL("image/png");
  const cameras = Object.fromEntries(["left", "right"].map((side) => {
    const c = S.views[side].camera;
    return [side, { target: c.target, yaw: c.yaw, pitch: c.pitch, distance: c.distance, fovY: c.fovY }];
  }));
  return { url, rects: viewRects(), scale: S.stage.canvas.width / S.stage.canvas.clientWidth, cameras, frames: framesNow() };
};

function trialJson(id) {  // a prefetched trial is used once: a later visit asks again (it may be rated by then)
  const p = S.trialCache.get(id) || api(`/api/trials/${id}`).then((r) => r.json());
  S.trialCache.delete(id);
  return p;
}

/** The views' width / height, as the cameras are framed for. */
function viewAspect() {
  const el = S.views.left.el;
  return Math.round(1000 * Math.max(el.clientWidth, 1) / Math.max(el.clientHeight, 1)) / 1000;
}

/** Each view's camera at every preset, framed by the server (the desktop's frame_camera). */
function camerasJson(id, aspect = viewAspect()) {
  const key = `${id}@${aspect}`;
  if (!S.cameraCache.has(key)) {
    const p = api(`/api/trials/${id}/cameras?aspect=${aspect}`).then((r) => r.json());
    p.catch(() => S.cameraCache.delete(key));
    S.cameraCache.set(key, p);
    if (S.cameraCache.size > 12) S.cameraCache.delete(S.cameraCache.keys().next().value);
  }
  return S.cameraCache.get(key);
}

function motionBytes(id, side) {
  const key = `${id}/${side}`;
  if (!S.motionCache.has(key)) {
    const p = api(`/api/trials/${id}/motion/${side}`).then((r) => r.arrayBuffer());
    p.catch(() => S.motionCache.delete(key));
    S.motionCache.set(key, p);
    if (S.motionCache.size > 12) S.motionCache.delete(S.motionCache.keys().next().value);
  }
  return S.motionCache.get(key);
}

// The body model: once per page (and by the browser's cache, under its content hash, once
// until it changes); ``id`` is the hash every skinned motion names.
function bodyBytes(id) {
  if (!S.bodyCache.has(id)) {
    const p = api(`/api/body/${id}`).then((r) => r.arrayBuffer());
    p.catch(() => S.bodyCache.delete(id));
    S.bodyCache.set(id, p);
  }
  return S.bodyCache.get(id);
}

async function ensureBody(id) {
  if (S.stage.body && S.stage.body.id === id) return;
  S.stage.setBody(decodeBody(await bodyBytes(id)), id);
}

// ------------------------------------------------------------------ outbox (unsent ratings)
const outbox = () => { try { return JSON.parse(localStorage.getItem(OUTBOX_KEY) || "[]"); } catch (_) { return []; } };
const saveOutbox = (list) => localStorage.setItem(OUTBOX_KEY, JSON.stringify(list));
const pendingFor = (id) => outbox().some((e) => e.trial === id && e.token === S.token);

async function sendEntry(entry) {
  const r = await api(`/api/trials/${entry.trial}/rating`, {
    // the entry's key names this rating: a retry after a lost answer is not stored twice
    method: "POST", headers: { "Content-Type": "application/json", "Idempotency-Key": entry.key }, body: JSON.stringify(entry.body),
  }, entry.token);
  saveOutbox(outbox().filter((e) => e.key !== entry.key));
  return r.json();
}

async function flushOutbox() {
  clearTimeout(S.retryTimer);
  S.retryTimer = null;
  for (const entry of outbox()) {
    try {
      const result = await sendEntry(entry);
      if (entry.token === S.token) markDone(entry.trial, result);
    } catch (err) {
      if (refusedForGood(err)) {
        // refused by the server (it will never accept it): say so, do not drop it silently
        saveOutbox(outbox().filter((e) => e.key !== entry.key));
        showBanner(`A rating saved while offline was refused by the server: ${err.message}. Please rate item ${positionOf(entry.trial)} again.`, "error");
        unmarkDone(entry.trial);
        continue;
      }
      scheduleRetry(err);
      return;
    }
  }
  S.retryDelay = 2000;
  updateConn();
}

function scheduleRetry(err) {
  if (S.retryTimer) return;
  const wait = S.retryDelay;
  S.retryDelay = Math.min(S.retryDelay * 2, 10000);
  S.retryTimer = setTimeout(flushOutbox, wait);
  updateConn(err instanceof ApiError ? (err.status === 401 ? "revoked" : "busy") : null, wait, err);
}

function setOnline(ok) {
  if (S.online === ok) return;
  S.online = ok;
  updateConn();
}

function updateConn(why = null, wait = null, err = null) {
  const n = outbox().filter((e) => e.token === S.token).length;
  const conn = $("conn");
  const retry = wait ? ` Retrying in ${Math.round(wait / 1000)} s.` : "";
  if (why === "revoked") {
    conn.dataset.state = "error";
    conn.textContent = "sign-in not valid";
    showBanner(`Your sign-in link is no longer valid. ${n} unsent rating(s) are kept in this browser; ask the organiser for a new link.`, "error");
    return;
  }
  if (why === "busy") {  // reached, but it could not store it just now
    conn.dataset.state = "pending";
    conn.textContent = `${n} unsent`;
    showBanner(`The rating server could not store your rating just now: ${err.message}. ${n} unsent rating(s) are kept in this browser and will be sent automatically.${retry}`, "offline");
    return;
  }
  if (!S.online) {
    conn.dataset.state = "offline";
    conn.textContent = "server unreachable";
    showBanner(`Cannot reach the rating server. ${n ? `${n} unsent rating(s) are kept in this browser and will be sent automatically.` : "Nothing you entered is lost."}${retry}`, "offline");
  } else {
    conn.dataset.state = n ? "pending" : "ok";
    conn.textContent = n ? `${n} unsent` : "connected";
    if ($("banner").dataset.kind === "offline") hideBanner();
  }
}

function showBanner(text, kind) {
  const b = $("banner");
  b.textContent = text;
  b.dataset.kind = kind;
  b.hidden = false;
}
function hideBanner() { $("banner").hidden = true; $("banner").dataset.kind = ""; }

// ------------------------------------------------------------------ progress
function positionOf(id) { const t = S.session.trials.find((x) => x.id === id); return t ? t.position : "?"; }

function markDone(id, result) {
  const t = S.session.trials.find((x) => x.id === id);
  if (t) t.done = t.serverDone = true;
  if (result && typeof result.done === "number") S.session.done = result.done;
  renderProgress();
}
function unmarkDone(id) {
  const t = S.session.trials.find((x) => x.id === id);
  if (t) t.done = Boolean(t.serverDone);
  renderProgress();
}

function renderProgress() {
  const total = S.session.total;
  const done = S.session.trials.filter((t) => t.done || pendingFor(t.id)).length;
  $("progress-text").textContent = `${done} of ${total} rated`;
  $("progress-fill").style.width = `${total ? (100 * done) / total : 0}%`;
  $("item-pos").textContent = `Item ${S.index + 1} of ${total}`;
}

// ------------------------------------------------------------------ trial
async function showTrial(index) {
  const t0 = performance.now();
  const entry = S.session.trials[index];
  S.index = index;
  S.loading = true;  // no drawing of the old item meanwhile: the main thread is the new one's
  renderProgress();
  let trial, cameras, buffers;
  try {
    [trial, cameras, ...buffers] = await Promise.all([
      trialJson(entry.id), camerasJson(entry.id),
      ...entry.sides.map((side) => motionBytes(entry.id, side)),
    ]);
  } catch (err) {
    S.loading = false;
    if (err instanceof ApiError) showBanner(`Could not load item ${index + 1}: ${err.message}`, "error");
    else { updateConn(); setTimeout(() => { if (S.index === index) showTrial(index); }, 3000); }
    return;
  }
  if (S.index !== index) return;  // the rater moved on while this loaded
  S.loading = false;
  const tFetched = performance.now();
  const motions = {};
  entry.sides.forEach((side, i) => { motions[side] = decodeMotion(buffers[i]); });
  try {
    for (const m of Object.values(motions)) if (m.skin) await ensureBody(m.bodyId);
  } catch (err) {
    S.loading = false;
    if (err instanceof ApiError) showBanner(`Could not load item ${index + 1}: ${err.message}`, "error");
    else { updateConn(); setTimeout(() => { if (S.index === index) showTrial(index); }, 3000); }
    return;
  }
  if (S.index !== index) return;
  S.trial = trial;
  S.motions = motions;
  S.cameras = cameras;
  const tDecoded = performance.now();
  ["left", "right"].forEach((side, i) => {
    const view = S.views[side];
    if (view.drawable) view.drawable.release();
    view.drawable = S.motions[side] ? S.stage.motion(S.motions[side], S.stage.look.body_colors[i]) : null;
    document.querySelector(`.view[data-side=${side}]`).classList.toggle("empty", !S.motions[side]);
  });
  S.duration = Math.max(...Object.values(S.motions).map((m) => (m.frames - 1) / m.fps), 0);
  S.time = 0;
  S.playing = true;
  S.fps = Math.max(...Object.values(S.motions).map((m) => m.fps));
  $("scrub").max = String(Math.max(1, Math.round(S.duration * S.fps)));
  for (const side of ["left", "right"]) S.viewpoint[side] = cameras[side] ? cameras[side].auto.preset : "three_quarter";
  frameViews();
  // the form: a draft from before a reload, else the rater's own earlier rating, else empty
  const draft = JSON.parse(localStorage.getItem(DRAFT_KEY(trial.id)) || "null");
  const prev = trial.previous;
  S.form = {};
  for (const side of trial.sides) {
    const src = (draft && draft.form[side]) || (prev && prev.ratings[side]) || { labels: {}, score: null };
    S.form[side] = { labels: { ...src.labels }, score: src.score ?? null };
  }
  S.preference = draft ? draft.preference : prev ? prev.preference : null;
  S.focusSide = trial.sides[0];
  S.focusField = 0;
  S.shownAt = performance.now();
  S.startedAt = new Date().toISOString();
  $("prompt").textContent = trial.prompt;
  $("form-status").textContent = prev ? `You rated this item before (revision ${prev.revision}); submitting again saves a new revision.` : "";
  renderForm();
  drawAll();
  S.stage.gl.finish();  // drawn, not just queued (on the screen two frames later: below)
  const tDrawn = performance.now();
  S.metrics.trialLoadMs.push(tDrawn - t0);
  const load = { fetch: tFetched - t0, decode: tDecoded - tFetched, uploadDraw: tDrawn - tDecoded };
  S.metrics.trialLoad.push(load);
  // on the screen: the browser has composited the frame holding the drawing once the frame
  // after it begins (software compositing reads every WebGL canvas back, ~50 ms a frame here)
  requestAnimationFrame(() => requestAnimationFrame(() => {
    load.sinceOpen = performance.now();  // since the page was opened (navigation start)
    load.shown = load.sinceOpen - t0;
  }));
  prefetch(index + 1);
}

function prefetch(index) {
  const next = S.session.trials[index];
  if (!next) return;
  if (!S.trialCache.has(next.id)) {
    const p = api(`/api/trials/${next.id}`).then((r) => r.json());
    p.catch(() => S.trialCache.delete(next.id));
    S.trialCache.set(next.id, p);
  }
  for (const side of next.sides) motionBytes(next.id, side).catch(() => {});
  camerasJson(next.id).catch(() => {});
}

/** Each view's camera at its viewpoint, as the server framed it for this motion; when the
 * views' shape has changed (a resized window), framed again for the new one. */
function frameViews() {
  for (const side of ["left", "right"]) {
    const c = S.cameras && S.cameras[side] && S.cameras[side][S.viewpoint[side]];
    if (c) S.views[side].camera.assign(c);
  }
  renderViewpoints();
  const aspect = viewAspect(), trialId = S.trial && S.trial.id;
  if (S.cameras && Math.abs(aspect / S.cameras.aspect - 1) > 0.01) {
    camerasJson(trialId, aspect).then((cameras) => {
      if (!S.trial || S.trial.id !== trialId) return;
      S.cameras = cameras;
      frameViews();
      drawAll();
    }).catch(() => {});
  }
}

function setViewpoint(side, name) {
  const sides = S.linked ? ["left", "right"] : [side];
  for (const s of sides) S.viewpoint[s] = name;
  frameViews();
  drawAll();
}

// ------------------------------------------------------------------ drawing and playback
function framesNow() {
  return ["left", "right"].map((side) => {
    const m = S.motions[side];
    return m ? Math.min(Math.floor(S.time * m.fps + 1e-6), m.frames - 1) : 0;
  });
}

function viewRects() {
  const base = S.stage.canvas.getBoundingClientRect();
  const out = {};
  for (const side of ["left", "right"]) {
    const r = S.views[side].el.getBoundingClientRect();
    out[side] = [r.left - base.left, r.top - base.top, r.width, r.height];
  }
  return out;
}

function drawAll(options = {}) {
  const frames = framesNow(), rects = viewRects();
  const views = ["left", "right"].map((side, i) => {
    const v = S.views[side];
    if (v.drawable && v.camera.follow) v.camera.update(v.drawable.root(frames[i]));
    return { rect: rects[side], camera: v.camera, motion: v.drawable, frame: frames[i], skeleton: S.skeleton };
  }).filter((v) => v.motion);
  S.stage.draw(views, options);
  S.drawn = frames.join(",");
  const frame = Math.round(S.time * (S.fps || 30));
  $("scrub").value = String(frame);
  $("time").textContent = `${S.time.toFixed(2)} / ${S.duration.toFixed(2)} s`;
  $("play").textContent = S.playing ? "Pause" : "Play";
}

function tick(now) {
  const dt = S.lastTick ? (now - S.lastTick) / 1000 : 0;
  S.lastTick = now;
  if (S.playing && S.duration > 0 && !S.loading) {
    S.time += Math.min(dt, 0.1) * SPEEDS[S.speed];
    if (S.time > S.duration) S.time = 0;  // loop: unlimited replays
    // redraw only when a shown frame changes (a 30 fps clip needs 30 draws a second, not 60)
    if (framesNow().join(",") !== S.drawn) drawAll();
  }
  requestAnimationFrame(tick);
}

function setSkeleton(on) {
  S.skeleton = on;
  $("skeleton").checked = on;
  drawAll();
}

function seek(t) { S.time = Math.min(Math.max(t, 0), S.duration); drawAll(); }
function togglePlay() { S.playing = !S.playing; drawAll(); }
function replay() { S.time = 0; S.playing = true; drawAll(); }
function setSpeed(i) { S.speed = Math.min(Math.max(i, 0), SPEEDS.length - 1); renderSpeeds(); }

async function submit() {
  const missing = missingFields();
  if (missing.length) {
    $("form-status").textContent = `Still to rate: ${missing.join(", ")}`;
    $("form-status").className = "warn";
    return;
  }
  const trial = S.trial;
  const body = {
    ratings: Object.fromEntries(trial.sides.map((s) => [s, { labels: S.form[s].labels, score: S.form[s].score }])),
    preference: trial.sides.length > 1 ? S.preference : null,
    time_spent_s: Math.round((performance.now() - S.shownAt) / 10) / 100,
    started_at: S.startedAt,
  };
  const entry = { key: `${trial.id}-${Date.now()}-${Math.random().toString(36).slice(2)}`, trial: trial.id, body, token: S.token };
  saveOutbox([...outbox(), entry]);  // kept before anything is sent: a crash or a lost connection loses nothing
  S.trialCache.delete(trial.id);
  $("submit").disabled = true;
  try {
    const result = await sendEntry(entry);
    markDone(trial.id, result);
    localStorage.removeItem(DRAFT_KEY(trial.id));
    $("form-status").className = "ok";
    $("form-status").textContent = `Saved (revision ${result.revision}).`;
  } catch (err) {
    $("submit").disabled = false;
    if (refusedForGood(err)) {
      saveOutbox(outbox().filter((e) => e.key !== entry.key));
      $("form-status").className = "warn";
      $("form-status").textContent = `Not saved: ${err.message}`;
      return;
    }
    localStorage.removeItem(DRAFT_KEY(trial.id));
    scheduleRetry(err);  // kept in the outbox; move on, it will be sent when the server is back
  }
  renderProgress();
  goNext();
}

function goNext() {
  const trials = S.session.trials;
  for (let k = 1; k <= trials.length; k++) {
    const i = (S.index + k) % trials.length;
    if (!trials[i].done && !pendingFor(trials[i].id)) return showTrial(i);
  }
  $("form-status").className = "ok";
  $("form-status").textContent = `All ${trials.length} items are rated. Thank you! You can still revise any item (PgUp / PgDn).`;
}

// ------------------------------------------------------------------ controls
function renderSpeeds() {
  const el = $("speeds");
  el.innerHTML = "";
  SPEEDS.forEach((s, i) => el.appendChild(choice(`${s}×`, S.speed === i, "speed", String(s), () => setSpeed(i))));
}

function renderViewpoints() {
  for (const el of document.querySelectorAll(".viewpoints")) {
    const side = el.dataset.side;
    el.innerHTML = "";
    for (const [name, text, key] of VIEWPOINTS) {
      const b = choice(text, S.viewpoint[side] === name, `view.${side}`, name, () => { S.activeView = side; setViewpoint(side, name); });
      b.title = `${text} view (${key})`;
      el.appendChild(b);
    }
    const orbit = document.createElement("span");
    orbit.className = "orbit-hint" + (S.viewpoint[side] === "orbit" ? " on" : "");
    orbit.textContent = "drag to orbit";
    el.appendChild(orbit);
    el.closest(".view").classList.toggle("active", S.activeView === side && !S.linked);
  }
}

function bindOrbit(side) {
  const canvas = S.views[side].el;
  let drag = null;
  canvas.addEventListener("pointerdown", (e) => { drag = [e.clientX, e.clientY]; canvas.setPointerCapture(e.pointerId); S.activeView = side; });
  canvas.addEventListener("pointerup", () => { drag = null; });
  canvas.addEventListener("pointermove", (e) => {
    if (!drag) return;
    const dx = e.clientX - drag[0], dy = e.clientY - drag[1];
    drag = [e.clientX, e.clientY];
    for (const s of S.linked ? ["left", "right"] : [side]) {
      S.views[s].camera.orbit(-dx * 0.4, dy * 0.4);
      S.viewpoint[s] = "orbit";
    }
    renderViewpoints();
    drawAll();
  });
  canvas.addEventListener("wheel", (e) => {
    e.preventDefault();
    for (const s of S.linked ? ["left", "right"] : [side]) S.views[s].camera.zoom(Math.exp(e.deltaY * 0.001));
    drawAll();
  }, { passive: false });
}

const KEYS = [
  ["Space", "play / pause"], ["R", "replay"], ["← / →", "step a frame (Shift: 1 s)"], [", / .", "slower / faster"],
  ["1 2 3 4 5", "front / side / top / 3⁄4 / follow"], ["V", "switch the view keys 1–5 act on"], ["L", "link / unlink views"],
  ["X", "x-ray: the skeleton inside the body"],
  ["A / B", "rate motion A / B"], ["↑ / ↓", "previous / next question"], ["− / =", "change the answer"],
  ["P", "preference: none → A → B → tie"], ["Enter", "submit & next"], ["PgUp / PgDn", "previous / next item"],
];

function renderKeys() {
  $("keys").innerHTML = `<span class="keys-title">Keyboard</span>` +
    KEYS.map(([k, what]) => `<span class="key"><kbd>${k}</kbd> ${what}</span>`).join("");
}

function onKey(e) {
  if (e.ctrlKey || e.metaKey || e.altKey || !S.trial) return;
  const k = e.key;
  const n = fields(S.trial).length;
  const handled = () => e.preventDefault();
  if (k === " ") { togglePlay(); handled(); }
  else if (k === "r" || k === "R") replay();
  else if (k === "ArrowLeft" || k === "ArrowRight") {
    S.playing = false;
    seek(S.time + (k === "ArrowLeft" ? -1 : 1) * (e.shiftKey ? 1 : 1 / (S.fps || 30)));
    handled();
  } else if (k === ",") setSpeed(S.speed - 1);
  else if (k === ".") setSpeed(S.speed + 1);
  else if ("12345".includes(k) && k.length === 1) setViewpoint(S.activeView, VIEWPOINTS[Number(k) - 1][0]);
  else if (k === "x" || k === "X") setSkeleton(!S.skeleton);
  else if (k === "v" || k === "V") { S.activeView = S.activeView === "left" ? "right" : "left"; renderViewpoints(); }
  else if (k === "l" || k === "L") { S.linked = !S.linked; $("linked").checked = S.linked; renderViewpoints(); }
  else if ((k === "a" || k === "A") && S.trial.sides.includes("left")) { S.focusSide = "left"; renderForm(); }
  else if ((k === "b" || k === "B") && S.trial.sides.includes("right")) { S.focusSide = "right"; renderForm(); }
  else if (k === "ArrowDown") { S.focusField = (S.focusField + 1) % n; renderForm(); handled(); }
  else if (k === "ArrowUp") { S.focusField = (S.focusField - 1 + n) % n; renderForm(); handled(); }
  else if (k === "=" || k === "+") stepValue(1);
  else if (k === "-" || k === "_") stepValue(-1);
  else if ((k === "p" || k === "P") && S.trial.sides.length > 1) {
    const order = [null, "left", "right", "tie"];
    S.preference = order[(order.indexOf(S.preference) + 1) % order.length];
    saveDraft(); renderForm();
  } else if (k === "Enter") { submit(); handled(); }
  else if (k === "PageDown") { if (S.index + 1 < S.session.total) showTrial(S.index + 1); handled(); }
  else if (k === "PageUp") { if (S.index > 0) showTrial(S.index - 1); handled(); }
}

// ------------------------------------------------------------------ start
async function start() {
  try {
    await takeLinkToken();
  } catch (err) {
    showBanner("Cannot reach the rating server. Retrying…", "offline");
    setTimeout(start, 3000);
    return;
  }
  S.token = localStorage.getItem(TOKEN_KEY);
  if (!S.token || S.badLink) {
    if (S.badLink) $("signin-text").textContent = "This sign-in link is not valid (unknown or revoked); ask the study's organiser for a new one.";
    $("signin").hidden = false;
    return;
  }
  // another tab may sign this browser in as someone else: this tab goes on as who it is, and says so
  window.addEventListener("storage", (e) => {
    if (e.key === TOKEN_KEY && e.newValue !== S.token && S.session) {
      showBanner(`This tab rates as ${S.session.rater}. Another tab signed this browser in with another link; reload to continue as that rater.`, "error");
    }
  });
  let shaders, prims;
  try {
    [S.session, shaders, prims] = await Promise.all([
      api("/api/session").then((r) => r.json()),
      api("/api/shaders").then((r) => r.json()),
      api("/api/primitives").then((r) => r.arrayBuffer()),
    ]);
  } catch (err) {
    if (err instanceof ApiError && err.status === 401) {
      $("signin-text").textContent = err.message;
      $("signin").hidden = false;
    } else {
      showBanner("Cannot reach the rating server. Retrying…", "offline");
      setTimeout(start, 3000);
    }
    return;
  }
  for (const t of S.session.trials) t.serverDone = t.done;
  $("signin").hidden = true;
  $("main").hidden = false;
  $("study-name").textContent = S.session.study.name;
  $("rater").textContent = `signed in as ${S.session.rater}`;
  if (S.session.body) bodyBytes(S.session.body.split("/").pop()).catch(() => {});  // while the rest starts
  if (!S.stage) {
    S.stage = new Stage($("stage"), shaders, decodePrimitives(prims));
    for (const side of ["left", "right"]) {
      S.views[side] = { camera: new Camera(), el: $(`viewport-${side}`), drawable: null };
      bindOrbit(side);
    }
  }
  renderKeys();
  renderSpeeds();
  $("play").onclick = () => togglePlay();
  $("replay").onclick = () => replay();
  $("scrub").oninput = (e) => { S.playing = false; seek(Number(e.target.value) / (S.fps || 30)); };
  $("linked").onchange = (e) => { S.linked = e.target.checked; renderViewpoints(); };
  $("skeleton").onchange = (e) => setSkeleton(e.target.checked);
  $("submit").onclick = () => submit();
  $("prev").onclick = () => { if (S.index > 0) showTrial(S.index - 1); };
  $("next").onclick = () => { if (S.index + 1 < S.session.total) showTrial(S.index + 1); };
  document.addEventListener("keydown", onKey);
  window.addEventListener("online", () => flushOutbox());
  window.addEventListener("resize", () => { frameViews(); drawAll(); });
  // resume: the first item neither rated on the server nor waiting in the outbox
  const first = S.session.trials.findIndex((t) => !t.done && !pendingFor(t.id));
  await showTrial(first >= 0 ? first : Math.max(S.session.trials.length - 1, 0));
  if (outbox().length) flushOutbox();
  updateConn();
  requestAnimationFrame(tick);
}

// a link opened in this tab while it is open (only the #fragment changes: no page load)
window.addEventListener("hashchange", () => { if (new URLSearchParams(location.hash.slice(1)).get("t")) location.reload(); });
start();
