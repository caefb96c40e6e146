// The parameter panel, built from the server's parameter table (GET /api/v1/schema): one control
// per key that may change while a session runs, with its unit and range. A change is sent as a
// JSON merge patch of the scene.

// The keys shown, in this order; others that are live stay reachable through the API.
const SHOWN = [
  '/fluid/viscosity', '/fluid/surface_tension', '/skin/wetting',
  '/adsorption/k', '/adsorption/d_adsorb', '/adsorption/a_adsorb',
  '/hardening/t_start', '/hardening/t_congealed', '/hardening/mu_congealed', '/hardening/curve', '/hardening/time_scale',
  '/time/cfl', '/time/max_dt',
];

function valueAt(doc, pointer) {
  return pointer.split('/').slice(1).reduce((o, k) => (o == null ? undefined : o[k]), doc);
}

function patchFor(pointer, value) {
  const keys = pointer.split('/').slice(1);
  const patch = {};
  let at = patch;
  keys.forEach((k, i) => { at = at[k] = i === keys.length - 1 ? value : {}; });
  return patch;
}

function format(v, unit) {
  if (typeof v !== 'number') return String(v);
  const a = Math.abs(v);
  const text = a !== 0 && (a < 1e-3 || a >= 1e4) ? v.toExponential(2) : Number(v.toPrecision(3)).toString();
  return unit ? `${text} ${unit}` : text;
}

/**
 * @param root    the element to fill
 * @param schema  GET /api/v1/schema
 * @param scene   () => the session's resolved scene (current values)
 * @param send    (patch) => Promise, PATCHes the session
 */
export function buildPanel(root, schema, scene, send) {
  root.textContent = '';
  const byPointer = new Map(schema.map((p) => [p.pointer, p]));
  let section = '';
  for (const pointer of SHOWN) {
    const p = byPointer.get(pointer);
    if (!p || !p.live) continue;
    const current = valueAt(scene(), pointer);
    if (current === undefined) continue;  // the stage is off in this scene
    const name = pointer.split('/')[1];
    if (name !== section) {
      section = name;
      const h = document.createElement('h3');
      h.textContent = section;
      root.appendChild(h);
    }
    const row = document.createElement('div');
    row.className = 'param';
    row.title = p.description;
    const label = document.createElement('div');
    label.className = 'name';
    const key = document.createElement('span');
    key.textContent = pointer.split('/').pop().replaceAll('_', ' ');
    const shown = document.createElement('span');
    shown.className = 'value';
    label.append(key, shown);
    row.appendChild(label);
    let input;
    if (p.choices && p.choices.length) {
      input = document.createElement('select');
      for (const c of p.choices) input.add(new Option(c, c, c === current, c === current));
      shown.textContent = '';
      input.onchange = () => send(patchFor(pointer, input.value));
    } else if (p.type === 'number' || p.type === 'integer') {
      // Ranges over three decades move on a log scale; a zero minimum starts just above zero.
      // A range around the current value: up to a thousand times it (the table's ranges are wide).
      const lo = p.min < 0 && current < 0 ? Math.max(p.min, 10 * current) : p.min;
      const hi = p.min < 0 && current < 0 ? Math.min(p.max, 0) : Math.min(p.max, Math.max(1000 * current, lo + 1e-12));
      const log = lo >= 0 && hi / Math.max(lo, hi * 1e-6) > 1e3;
      const floor = Math.max(lo, hi * 1e-6);
      const toSlider = (v) => (log ? Math.log(Math.max(v, floor) / floor) / Math.log(hi / floor) : (v - lo) / (hi - lo));
      const fromSlider = (s) => (log ? floor * Math.pow(hi / floor, s) : lo + s * (hi - lo));
      input = document.createElement('input');
      input.type = 'range';
      input.min = '0';
      input.max = '1';
      input.step = '0.001';
      input.value = String(toSlider(current));
      input.dataset.pointer = pointer;
      shown.textContent = format(current, p.unit);
      let timer = null;
      input.oninput = () => {
        let v = fromSlider(Number(input.value));
        if (p.type === 'integer') v = Math.round(v);
        if (lo === 0 && Number(input.value) === 0) v = 0;
        shown.textContent = format(v, p.unit);
        clearTimeout(timer);
        timer = setTimeout(() => send(patchFor(pointer, Number(v.toPrecision(4)))), 200);
      };
    } else {
      continue;
    }
    input.setAttribute('aria-label', pointer);
    row.appendChild(input);
    root.appendChild(row);
  }
}
