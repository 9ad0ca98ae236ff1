// The rating form: each motion's rubric questions and score, the preference, drafts kept
// across a reload, and the keyboard's way through it.
import { $, DRAFT_KEY, S, SIDE_NAME } from "./state.js";

export function dimensionsFor(trial) {
  return S.session.rubric.dimensions.filter((d) => d.applies_to === "all" || trial.multi_action);
}
export function fields(trial) { return [...dimensionsFor(trial).map((d) => d.key), "score"]; }

export function human(key) { return key.replace(/_/g, " "); }

export function renderForm() {
  const trial = S.trial;
  for (const side of ["left", "right"]) {
    const el = $(`form-${side}`);
    el.innerHTML = "";
    el.classList.toggle("hidden", !trial.sides.includes(side));
    if (!trial.sides.includes(side)) continue;
    el.classList.toggle("focus", S.focusSide === side);
    const head = document.createElement("div");
    head.className = "form-head";
    head.innerHTML = `<span class="tag">${SIDE_NAME[side]}</span> Motion ${SIDE_NAME[side]}`;
    el.appendChild(head);
    const f = S.form[side];
    fields(trial).forEach((key, i) => {
      const row = document.createElement("div");
      row.className = "field" + (S.focusSide === side && S.focusField === i ? " focused" : "");
      const title = document.createElement("div");
      title.className = "field-title";
      const seg = document.createElement("div");
      seg.className = "seg";
      if (key === "score") {
        title.textContent = "Overall score (1 = worst, 10 = best)";
        for (let v = S.session.score_range[0]; v <= S.session.score_range[1]; v++) {
          seg.appendChild(choice(String(v), f.score === v, `${side}.score`, String(v), () => { f.score = v; changed(side, i); }));
        }
      } else {
        const dim = S.session.rubric.dimensions.find((d) => d.key === key);
        title.textContent = dim.question || human(dim.key);
        for (const lab of dim.labels) {
          const b = choice(human(lab.key), f.labels[key] === lab.key, `${side}.${key}`, lab.key, () => { f.labels[key] = lab.key; changed(side, i); });
          b.title = lab.text;
          seg.appendChild(b);
        }
        const chosen = dim.labels.find((l) => l.key === f.labels[key]);
        if (chosen && chosen.text) { const d = document.createElement("div"); d.className = "hint"; d.textContent = chosen.text; row.appendChild(d); }
      }
      row.prepend(seg);
      row.prepend(title);
      el.appendChild(row);
    });
  }
  const pref = $("preference");
  pref.innerHTML = "";
  const two = trial.sides.length > 1;
  pref.parentElement.classList.toggle("disabled", !two);
  for (const [value, text] of [[null, "None"], ["left", "A better"], ["right", "B better"], ["tie", "Tie"]]) {
    const b = choice(text, S.preference === value, "preference", String(value), () => { S.preference = value; saveDraft(); renderForm(); });
    b.disabled = !two;
    pref.appendChild(b);
  }
  const missing = missingFields();
  $("submit").disabled = false;
  $("submit").classList.toggle("ready", !missing.length);
}

export function choice(text, on, field, value, onClick) {
  const b = document.createElement("button");
  b.type = "button";
  b.textContent = text;
  b.className = on ? "on" : "";
  b.dataset.field = field;
  b.dataset.value = value;
  b.addEventListener("click", (e) => { onClick(); e.currentTarget.blur(); });
  return b;
}

function changed(side, fieldIndex) {
  S.focusSide = side;
  S.focusField = fieldIndex;
  saveDraft();
  renderForm();
}

export function saveDraft() {
  localStorage.setItem(DRAFT_KEY(S.trial.id), JSON.stringify({ form: S.form, preference: S.preference }));
}

export function missingFields() {
  const out = [];
  for (const side of S.trial.sides) {
    for (const key of fields(S.trial)) {
      const f = S.form[side];
      if (key === "score" ? f.score == null : !f.labels[key]) out.push(`${SIDE_NAME[side]}: ${human(key)}`);
    }
  }
  return out;
}

export function stepValue(delta) {
  const side = S.focusSide, key = fields(S.trial)[S.focusField], f = S.form[side];
  if (key === "score") {
    const [lo, hi] = S.session.score_range;
    f.score = Math.min(hi, Math.max(lo, (f.score ?? (delta > 0 ? 5 : 6)) + delta));  // as the desktop screen
  } else {
    const labels = S.session.rubric.dimensions.find((d) => d.key === key).labels.map((l) => l.key);
    const i = labels.indexOf(f.labels[key]);
    const next = i < 0 ? (delta > 0 ? 0 : labels.length - 1) : (i + delta + labels.length) % labels.length;
    f.labels[key] = labels[next];
  }
  saveDraft();
  renderForm();
}

