// /docs: the HTTP API drawn from /openapi.json, with nothing loaded from another host (the
// robot's network is often offline). Each route: its summary and description, its parameters,
// the bodies it takes and the answers it gives, every schema unfolded with its field docs.

const $ = (tag, attrs = {}, ...children) => {
  const node = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) node.setAttribute(k, v);
  for (const c of children) node.append(c);
  return node;
};

let spec = null;

function resolve(schema) {
  while (schema && schema.$ref) {
    const path = schema.$ref.replace(/^#\//, "").split("/");
    schema = path.reduce((o, k) => (o ? o[k] : undefined), spec) || {};
  }
  return schema || {};
}

function refName(schema) {
  return schema && schema.$ref ? schema.$ref.split("/").pop() : null;
}

// A one-line type: "number", "array of Shot", "Shot or null", "[number, number]".
function typeText(schema) {
  const name = refName(schema);
  if (name) return name;
  if (schema.anyOf || schema.oneOf) {
    return (schema.anyOf || schema.oneOf).map(typeText).join(" or ");
  }
  if (schema.enum) return schema.enum.map((v) => JSON.stringify(v)).join(" | ");
  if (schema.const !== undefined) return JSON.stringify(schema.const);
  if (schema.type === "array") {
    if (schema.prefixItems) return `[${schema.prefixItems.map(typeText).join(", ")}]`;
    return `array of ${schema.items ? typeText(schema.items) : "any"}`;
  }
  if (schema.type === "object" && schema.additionalProperties && !schema.properties) {
    return `object of ${typeText(schema.additionalProperties)}`;
  }
  if (schema.format === "binary") return "bytes";
  return schema.type || "any";
}

// The object schemas a schema refers to (to unfold them below it), depth first, once each.
function modelsIn(schema, seen) {
  const out = [];
  const visit = (s) => {
    if (!s || typeof s !== "object") return;
    const name = refName(s);
    if (name) {
      if (seen.has(name)) return;
      seen.add(name);
      out.push(name);
      visit(resolve(s));
      return;
    }
    for (const v of Object.values(s)) {
      if (Array.isArray(v)) v.forEach(visit);
      else if (typeof v === "object") visit(v);
    }
  };
  visit(schema);
  return out;
}

function fieldsTable(schema) {
  const s = resolve(schema);
  const props = s.properties || {};
  if (!Object.keys(props).length) return $("p", { class: "muted" }, typeText(schema));
  const required = new Set(s.required || []);
  const table = $("table", { class: "fields" },
    $("tr", {}, $("th", {}, "field"), $("th", {}, "type"), $("th", {}, "meaning")));
  for (const [name, p] of Object.entries(props)) {
    table.append($("tr", {},
      $("td", {}, $("code", {}, name), required.has(name) ? "" : $("span", { class: "muted" }, " optional")),
      $("td", {}, typeText(p)),
      $("td", {}, p.description || resolve(p).description || "")));
  }
  return table;
}

function schemaBlock(schema) {
  const block = $("div", { class: "schema" });
  const name = refName(schema);
  if (name || resolve(schema).properties) {
    block.append($("p", {}, $("strong", {}, name || "object"),
                   resolve(schema).description ? ` — ${resolve(schema).description}` : ""));
    block.append(fieldsTable(schema));
  } else {
    block.append($("p", {}, typeText(schema)));
  }
  for (const inner of modelsIn(resolve(schema), new Set(name ? [name] : []))) {
    const s = resolve({ $ref: `#/components/schemas/${inner}` });
    const d = $("details", {}, $("summary", {}, inner + (s.description ? ` — ${s.description}` : "")));
    d.append(fieldsTable({ $ref: `#/components/schemas/${inner}` }));
    block.append(d);
  }
  return block;
}

function contentList(content) {
  const list = $("div");
  for (const [media, body] of Object.entries(content || {})) {
    list.append($("p", { class: "media" }, $("code", {}, media)));
    if (body.schema) list.append(schemaBlock(body.schema));
  }
  return list;
}

function operation(path, method, op) {
  const card = $("section", { class: "card route", id: `${method}-${path}` });
  card.append($("h2", {}, $("span", { class: `method method-${method}` }, method.toUpperCase()),
                " ", $("code", {}, path), op.summary ? ` — ${op.summary}` : ""));
  if (op.description) {
    for (const para of op.description.split("\n\n")) card.append($("p", {}, para.replaceAll("``", "")));
  }
  if (op.parameters && op.parameters.length) {
    card.append($("h3", {}, "parameters"));
    const t = $("table", { class: "fields" });
    for (const p of op.parameters) {
      t.append($("tr", {}, $("td", {}, $("code", {}, p.name)), $("td", {}, p.in),
                 $("td", {}, typeText(p.schema || {})), $("td", {}, p.description || "")));
    }
    card.append(t);
  }
  if (op.requestBody) {
    card.append($("h3", {}, "request body"));
    if (op.requestBody.description) card.append($("p", {}, op.requestBody.description));
    card.append(contentList(op.requestBody.content));
  }
  card.append($("h3", {}, "responses"));
  for (const [status, r] of Object.entries(op.responses || {})) {
    const d = $("details", status.startsWith("2") ? { open: "" } : {},
                $("summary", {}, $("strong", {}, status), ` ${r.description || ""}`));
    d.append(contentList(r.content));
    card.append(d);
  }
  return card;
}

async function main() {
  const root = document.getElementById("docs");
  try {
    const r = await fetch("/openapi.json");
    spec = await r.json();
  } catch (err) {
    root.textContent = `could not read /openapi.json: ${err}`;
    return;
  }
  root.innerHTML = "";
  const intro = $("section", { class: "card" }, $("h2", {}, `${spec.info.title} ${spec.info.version}`));
  if (spec.info.description) intro.append($("p", {}, spec.info.description));
  const toc = $("ul", { class: "toc" });
  intro.append(toc);
  root.append(intro);
  for (const [path, methods] of Object.entries(spec.paths)) {
    for (const [method, op] of Object.entries(methods)) {
      toc.append($("li", {}, $("a", { href: `#${method}-${path}` }, `${method.toUpperCase()} ${path}`),
                 op.summary ? ` — ${op.summary}` : ""));
      root.append(operation(path, method, op));
    }
  }
  document.body.dataset.ready = "1";
}

main();
