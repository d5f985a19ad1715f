// What a Flamenco Manager gives a job type's compileJob(), enough to compile one job:
//     node tests/flamenco_manager.js JOB_TYPE.js JOB.json   -> prints the job's tasks as JSON
// JOB.json: {"name", "settings": {...}, "created": ISO time}. The globals are the Manager's
// (author.Task / author.Command, path, frameChunker, print, formatTimestampLocal), written from
// Flamenco's job-compiler documentation; frameChunker splits the frames ("1-10, 20") into
// chunks of chunk_size frames, each written as ranges ("1-4", "5-8", "9-10,20").
"use strict";
const fs = require("fs");
const nodePath = require("path");
const vm = require("vm");

function explode(frames) {
    const out = new Set();
    for (const part of String(frames).split(",")) {
        const p = part.trim();
        if (!p) continue;
        const m = p.match(/^(-?\d+)(?:-(-?\d+))?$/);
        if (!m) throw `bad frame range ${p}`;
        const a = parseInt(m[1]), b = m[2] === undefined ? a : parseInt(m[2]);
        for (let f = a; f <= b; f++) out.add(f);
    }
    return [...out].sort((x, y) => x - y);
}

function compact(frames) {
    const parts = [];
    let start = frames[0], prev = frames[0];
    for (const f of frames.slice(1).concat([null])) {
        if (f !== null && f === prev + 1) { prev = f; continue; }
        parts.push(start === prev ? `${start}` : `${start}-${prev}`);
        start = prev = f;
    }
    return parts.join(",");
}

function frameChunker(frames, chunkSize) {
    const all = explode(frames), chunks = [];
    for (let i = 0; i < all.length; i += chunkSize) chunks.push(compact(all.slice(i, i + chunkSize)));
    return chunks;
}

const author = {
    Task(name, type) {
        return { name, type, commands: [], dependencies: [],
                 addCommand(c) { this.commands.push(c); }, addDependency(t) { this.dependencies.push(t.name); } };
    },
    Command(name, parameters) { return { name, parameters }; },
};

const path = {
    join: (...p) => nodePath.posix.join(...p),
    dirname: (p) => nodePath.posix.dirname(p),
    basename: (p) => nodePath.posix.basename(p),
    stem: (p) => nodePath.posix.parse(p).name,
};

const [jobTypeFile, jobFile] = process.argv.slice(2);
const job = JSON.parse(fs.readFileSync(jobFile, "utf8"));
job.tasks = [];
job.addTask = (t) => job.tasks.push(t);
const context = vm.createContext({ author, path, frameChunker, print: (...a) => console.error(...a),
                                   formatTimestampLocal: (t) => String(t).replace(/[-:]/g, "").slice(0, 15) });
vm.runInContext(fs.readFileSync(jobTypeFile, "utf8") + "\n;this.JOB_TYPE = JOB_TYPE;", context);
if (!context.JOB_TYPE || !context.JOB_TYPE.label) throw "the job type has no JOB_TYPE";
context.compileJob(job);
console.log(JSON.stringify({ label: context.JOB_TYPE.label, settings: job.settings,
                             tasks: job.tasks.map(({ name, type, commands }) => ({ name, type, commands })) }));
